%YAML:1.0
---
cameras:
   -
      name: "1"
      intrinsic: !!opencv-matrix
         rows: 3
         cols: 3
         dt: d
         data: [ 1000., 0.5, 640., 0., 1000., 360., 0., 0., 1. ]
      dist: !!opencv-matrix
         rows: 1
         cols: 8
         dt: d
         data: [ 0.1, 0.01, 0., 0., 0., 0., 0., 0. ]
      rotation_vector: [ 0., 0., 0. ]
      translation_vector: [ 0., 0., 5000. ]
   -
      name: 2
      camera_matrix: [ 900., 0., 640., 0., 900., 360., 0., 0., 1. ]
      rotation: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]
      t: [ 10., 20., 3000. ]
