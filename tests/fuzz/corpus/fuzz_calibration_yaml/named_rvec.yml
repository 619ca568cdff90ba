%YAML:1.0
---
C1:
   camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 150., 0., 82.5, 0., 151.5, 57.5, 0., 0., 1. ]
   distortion_coefficients: !!opencv-matrix
      rows: 1
      cols: 5
      dt: d
      data: [ -0.2, 0.05, 1.0e-03, -5.0e-04, 0.01 ]
   rvec: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 1.9, 0.4, -0.3 ]
   tvec: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 0.1, -0.5, 3.4 ]
   image_width: 160
   image_height: 120
C2:
   K: [ 130., 0., 80., 0., 130., 60., 0., 0., 1. ]
   D: [ 0.1, -0.02, 0., 0.002 ]
   R: [ [ 1., 0., 0. ], [ 0., 0., -1. ], [ 0., 1., 0. ] ]
   T: [ 0., 1.5, 4. ]
   image_size: [ 160, 120 ]
