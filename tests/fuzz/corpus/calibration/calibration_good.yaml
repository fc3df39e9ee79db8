# Two cameras, one object with two markers (hand-written fixture).
format: mctrack-calibration
version: 1
reference_camera: cam0
cameras:
  - id: cam0
    width: 640
    height: 480
    model: pinhole-radtan
    K: [600.5, 601.25, 320.0, 240.0]
    dist: [-0.2, 0.05, 0.001, -0.001, 0.0]
    rig_from_camera: {q: [1.0, 0.0, 0.0, 0.0], t: [0.0, 0.0, 0.0]}
  - id: cam1
    width: 1280
    height: 800
    model: fisheye-equidistant
    K: [400.0, 400.0, 640.0, 400.0]
    dist: [-0.02, 0.01, -0.003, 0.0005]
    rig_from_camera:
      q: [0.7071067811865476, 0.0, 0.7071067811865476, 0.0]
      t: [0.5, -0.1, 0.25]
objects:
  - id: box
    reference_marker: 3
    markers:
      - id: 7
        size: 0.04
        object_from_marker: {q: [0.0, 1.0, 0.0, 0.0], t: [0.1, 0.0, 0.0]}
      - id: 3
        size: 0.04
        object_from_marker: {q: [1.0, 0.0, 0.0, 0.0], t: [0.0, 0.0, 0.0]}
