calibration: calibration.yaml
lcm: {url: "memq://", status_channel: MCTRACK_STATUS}
cameras:
  - {id: cam1, backend: sim, params: {preset: rig3, fps: 60, preload_frames: 4}, pool_frames: 3}
  - {id: cam0, backend: replay, params: {path: rec, fps: 30, realtime: false, loop: true}}
objects: [box]
detector: {roi_search: true, full_frame_every_n: 10}
tracker: {loss: cauchy, loss_px: 2.0, outlier_px: 2.5, lost_after_frames: 5}
frame_sets: {tolerance_fraction: 0.25, deadline_ms: 50}
threads: 2
log_level: debug
