<?xml version="1.0"?>
<opencv_storage>
<C1>
  <camera_matrix type_id="opencv-matrix">
    <rows>3</rows>
    <cols>3</cols>
    <dt>d</dt>
    <data>
      150. 0. 82.5 0. 151.5 57.5 0. 0. 1.</data></camera_matrix>
  <distortion_coefficients type_id="opencv-matrix">
    <rows>1</rows>
    <cols>5</cols>
    <dt>d</dt>
    <data>
      -0.2 0.05 1.0e-03 -5.0e-04 0.01</data></distortion_coefficients>
  <R type_id="opencv-matrix">
    <rows>3</rows>
    <cols>3</cols>
    <dt>d</dt>
    <data>
      1. 0. 0. 0. -1. 0. 0. 0. -1.</data></R>
  <T type_id="opencv-matrix">
    <rows>3</rows>
    <cols>1</cols>
    <dt>d</dt>
    <data>
      0. 0. 3.</data></T>
  <image_width>160</image_width>
  <image_height>120</image_height></C1>
</opencv_storage>
