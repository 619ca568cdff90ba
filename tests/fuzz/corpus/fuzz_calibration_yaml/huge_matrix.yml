%YAML:1.0
---
C1:
   K: !!opencv-matrix
      rows: 100000000
      cols: 100000000
      dt: d
      data: [ 1., 2., 3. ]
   rvec: [ 0., 0., nan ]
   tvec: [ .inf, 0., 1. ]
