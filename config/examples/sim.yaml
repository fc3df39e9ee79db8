# mctrackd on the simulated rig (no cameras; keys: docs/daemon.md). Two cameras of the
# paper-r0.9 preset, free-running: each on its own clock, cam1 exposing 8 ms after cam0 and
# 50 ppm faster, so frame sets group by nearest time stamps and the tracker compensates the
# skew (docs/cameras.md, "Synchronisation"). For synchronised cameras drop trigger,
# time_offset_ms and rate_ppm (the default `trigger: software`: one trigger clock for the rig).
#   mctrackd --check-config config/examples/sim.yaml
calibration: calibration.yaml       # relative to this file; cam0 and cam1 must be in it
cameras:
  - id: cam0
    backend: sim
    params: {preset: paper-r0.9, fps: 30, seed: 1, trigger: freerun, time_offset_ms: 0}
  - id: cam1
    backend: sim
    params: {preset: paper-r0.9, fps: 30, seed: 1, trigger: freerun, time_offset_ms: 8,
             rate_ppm: 50}
frame_sets:
  tolerance_fraction: 0.4           # free-running: a frame joins the nearest set within 0.4 period
tracker:
  skew_compensation: true           # corners moved to the set's time (constant velocity)
lcm:
  url: "udpm://239.255.76.67:7667?ttl=0"
