%YAML:1.0
---e_height: 480
cam-ra_matrix: !!opencv-matrix
   rows: 3

   d………………………………………………………0
cam-ra_matrix: !!opencv-matrix
   rows: 3

   d………………………………………………………………………………………………………………………{z……………………………………………………………ata: [ -1.2, 0.0))), 001, -0.001, 0., 0., 0., 0. ]
