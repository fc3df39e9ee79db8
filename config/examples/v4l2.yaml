# mctrackd with V4L2 cameras (USB webcams, CSI bridges, vivid): one /dev/videoN per camera.
# They free-run (no trigger): frame sets group by nearest timestamps. Keys: docs/daemon.md,
# the backend: docs/cameras.md ("V4L2"). Check it without the cameras:
#   mctrackd --check-config config/examples/v4l2.yaml
calibration: calibration.yaml       # relative to this file; cam0 and cam1 must be in it

cameras:
  - id: cam0
    backend: v4l2
    params:
      device: /dev/video0           # the capture node (v4l2-ctl --list-devices)
      format: GREY                  # GREY | Y16 (8 MSBs kept) | YUYV (Y kept) | MJPEG (decoded)
      # width: 640                  # default: the calibrated size, which it must equal
      # height: 480
      fps: 30                       # requested (VIDIOC_S_PARM); every camera's must be equal
      buffers: 4                    # driver MMAP buffers, 4..32
      exposure_us: 8000             # V4L2_CID_EXPOSURE_ABSOLUTE (manual); unset: keep
      gain: 16                      # V4L2_CID_GAIN in the driver's units; unset: keep
    pool_frames: 8
  - id: cam1
    backend: v4l2
    params: {device: /dev/video2, format: MJPEG, fps: 30}

lcm:
  url: "udpm://239.255.76.67:7667?ttl=0"
