# mctrackd replaying a recorded session (image folder layout A, config/image_folder.h; keys:
# docs/daemon.md): the cameras of the recording, at the recorded time stamps (timestamps.csv)
# or at `fps`. All replay cameras share one recording and its parameters.
#   mctrackd --check-config config/examples/replay.yaml
calibration: calibration.yaml       # relative to this file; cam0 and cam1 must be in it
cameras:
  - {id: cam0, backend: replay, params: {path: recording, fps: 30, realtime: true, loop: false}}
  - {id: cam1, backend: replay, params: {path: recording, fps: 30, realtime: true, loop: false}}
lcm:
  url: "udpm://239.255.76.67:7667?ttl=0"
