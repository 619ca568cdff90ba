%YAML:1.0
---
names:
   - "1"
   - "2"
K_1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1000., 0., 640., 0., 1000., 360., 0., 0., 1. ]
dist_1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R_1: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
Rot_1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T_1: [ 0., 0., 4. ]
K_2: [ 900., 0., 640., 0., 900., 360., 0., 0., 1. ]
R_2: [ 0., 1.5707963, 0. ]
T_2: [ 0., 0., 4. ]
