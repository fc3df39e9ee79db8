# mctrackd with four GigE Vision cameras through Aravis (keys: docs/daemon.md, wiring and network
# tuning: docs/cameras.md). Software trigger at 60 Hz: mctrackd fires TriggerSoftware on every
# camera on the same CLOCK_MONOTONIC grid. One trigger mode and one fps for every camera of a
# config: for a trigger generator wired to every camera give each of them `trigger: hardware`,
# `trigger_source: Line1` (its input line), `trigger_activation: FallingEdge` as wired, and
# `fps:` the generator's rate.
calibration: calibration.yaml
cameras:
  - {id: cam0, backend: aravis, params: {serial: "22334455", fps: 60, exposure_us: 2000}}
  - {id: cam1, backend: aravis, params: {device: Basler-22334456, fps: 60, exposure_us: 2000}}
  - id: cam2
    backend: aravis
    params:
      device: 192.168.10.13     # by IP address
      fps: 60
      pixel_format: Mono12      # shifted to 8 bits (the 8 most significant bits)
      exposure_us: 2000
      gain: 3
      packet_size: 8192         # jumbo frames: MTU 9000 on the NIC and the switch
      packet_delay_ns: 2000     # cameras sharing one link: spread their packets
  - id: cam3
    backend: aravis
    params:
      serial: "22334458"
      fps: 60
      exposure_us: 2000
