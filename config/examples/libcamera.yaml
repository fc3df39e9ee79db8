# mctrackd with libcamera cameras (Raspberry Pi / SoC sensors, UVC through libcamera). Camera
# ids as `cam -l` (libcamera-tools) prints them. Keys: docs/daemon.md, the backend:
# docs/cameras.md ("libcamera"). Check it without the cameras:
#   mctrackd --check-config config/examples/libcamera.yaml
calibration: calibration.yaml       # relative to this file; cam0 must be in it

cameras:
  - id: cam0
    backend: libcamera
    params:
      camera: "/base/soc/i2c0mux/i2c@1/imx296@1a"
      role: raw                     # raw | viewfinder (libcamera StreamRole)
      format: R8                    # R8 | YUYV | MJPEG (libcamera pixel format names)
      # width: 640                  # default: the calibrated size, which it must equal
      # height: 480
      fps: 60                       # controls::FrameDurationLimits; every camera's must be equal
      buffers: 4                    # frame buffers = requests in flight, 2..32
      exposure_us: 4000             # controls::ExposureTime with AeEnable off; unset: keep
      gain: 2.0                     # controls::AnalogueGain (factor >= 1); unset: keep

lcm:
  url: "udpm://239.255.76.67:7667?ttl=0"
