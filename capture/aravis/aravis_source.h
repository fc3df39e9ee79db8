// A GigE Vision / USB3 Vision camera through libaravis 0.8, as a CameraSource (camera_source.h).
// The camera is opened and configured at Configure (and again at Start when it was lost), the
// stream's buffers ARE the frame pool's buffers for Mono8 (no per-frame copy); one capture thread
// pops filled buffers (O(1) work for Mono8: stamp, count, Deliver, re-queue a free pool buffer).
// Software trigger: a per-camera trigger thread fires TriggerSoftware at `fps` on the
// CLOCK_MONOTONIC grid k / fps, so every camera of the process fires at the same instants and a
// camera whose GVCP requests time out delays only its own triggers.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "capture/source/camera_source.h"

namespace mct::capture {

enum class AravisTrigger { kFreerun, kSoftware, kHardware };

struct AravisOptions {
  std::string device;  // Aravis device id ("Vendor-Serial" / "Vendor-Model-Serial") or IP, or ...
  std::string serial;  // ... a serial number, looked up in the device list (exactly one of two)
  std::string pixel_format = "Mono8";  // see CameraPixels (aravis_frames.h)
  int offset_x = 0;                    // ROI origin (sensor px after binning); the ROI size
  int offset_y = 0;                    // is the SourceConfig's width x height
  int binning = 1;                     // horizontal and vertical; 1 = off (not written)
  std::optional<double> exposure_us;   // unset: keep the camera's
  std::optional<double> gain_db;       // unset: keep the camera's
  AravisTrigger trigger = AravisTrigger::kSoftware;
  double fps = 30.0;  // software: trigger rate; freerun: AcquisitionFrameRate; hardware: expected
  std::string trigger_source = "Line0";           // hardware: TriggerSource
  std::string trigger_activation = "RisingEdge";  // hardware: TriggerActivation
  int packet_size = 0;                            // GigE GevSCPSPacketSize; 0 = negotiate
  int64_t packet_delay_ns = 0;                    // GigE inter-packet delay; 0 = keep
  bool packet_resend = true;                      // GigE packet resend requests
  int stream_buffers = 0;  // Aravis buffers queued (non-Mono8 staging); 0 = pool size
  bool Check(std::string* why = nullptr) const;
};

struct AravisStats {
  uint64_t frames_lost = 0;  // frame-id gaps + incomplete buffers + stream underruns
  uint64_t incomplete = 0;   // buffers not SUCCESS (missing packets, timeout, ...)
  uint64_t id_gaps = 0;      // frames missing between consecutive frame ids
  uint64_t triggers = 0;     // software triggers fired
  uint64_t trigger_errors = 0;
  int64_t clock_offset_ns = 0;  // host CLOCK_MONOTONIC - camera timestamp (running estimate)
  uint64_t last_frame_id = 0;
  int64_t last_camera_ns = 0;     // the camera's own timestamp of the last frame
  uint64_t reopens = 0;           // camera (re)opened
  uint64_t frames_converted = 0;  // frames copied from a staging buffer (non-Mono8 formats)
};

class AravisSource final : public CameraSource {
 public:
  explicit AravisSource(AravisOptions options);
  ~AravisSource() override;

  const AravisOptions& options() const { return options_; }
  AravisStats stats() const;
  // The device id the camera was opened with (after serial lookup); empty before Configure.
  std::string device_id() const;
  // Reads a string / integer / float feature of the open camera back (tests: trigger and
  // stream settings written at Configure). Error when closed or the feature is missing.
  Result<std::string> ReadString(const std::string& feature);
  Result<double> ReadNumber(const std::string& feature);
  // Fires TriggerSoftware once now (the trigger thread does this at `fps`; tests call it).
  Status FireSoftwareTrigger();

 protected:
  Status OnConfigure(const SourceConfig& config) override;
  Status OnStart() override;
  void OnStop() override;

 private:
  Status StartBackend();  // OnStart's work: (re)open, stream, acquisition, threads
  struct Impl;
  AravisOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mct::capture
