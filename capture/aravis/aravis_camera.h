// One open Aravis camera and its stream (internal to capture/aravis): device lookup by serial,
// feature writes with one clear error each ("camera 'cam0' (DEVICE): FEATURE: what"), GigE
// stream settings, and the control-lost flag. Feature calls are serialised by one mutex (the
// control thread, the trigger thread and tests use them); Push/Pop are the stream's own
// thread-safe queue calls and take no lock.
#pragma once

#include <arv.h>

#include <atomic>
#include <mutex>
#include <string>

#include "capture/aravis/aravis_frames.h"
#include "capture/aravis/aravis_source.h"

namespace mct::capture {

class AravisCamera {
 public:
  AravisCamera() = default;
  ~AravisCamera() { Close(); }
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  Status Open(const AravisOptions& options, const SourceConfig& config);
  void Close();  // destroys the stream too
  bool is_open() const { return camera_ != nullptr; }
  bool lost() const { return lost_.load(std::memory_order_relaxed); }
  const std::string& device_id() const { return device_id_; }
  CameraPixels pixels() const { return pixels_; }
  // Mono8 whose payload fits the pool buffer: Aravis fills pool buffers directly.
  bool zero_copy() const { return zero_copy_; }

  // Creates the stream (the first one negotiates the GigE packet size) with its resend policy;
  // for formats converted on arrival, queues `staging` buffers of the camera's payload.
  Status CreateStream(const AravisOptions& options, const SourceConfig& config, int staging);
  void DestroyStream();  // frees the buffers still queued in it
  Status StartAcquisition();
  void StopAcquisition();  // errors ignored (the camera may be gone)
  void Push(ArvBuffer* b) { arv_stream_push_buffer(stream_, b); }
  ArvBuffer* Pop(uint64_t timeout_us) { return arv_stream_timeout_pop_buffer(stream_, timeout_us); }
  // Frames the camera sent while no buffer was queued (whole frames dropped by Aravis): those
  // of destroyed streams plus the live stream's as of the last PollUnderruns (capture thread).
  uint64_t underruns() const { return underruns_.load() + live_underruns_.load(); }
  void PollUnderruns();

  Status SoftwareTrigger();
  // One register read over the control channel: GVCP READREG of the bootstrap Control Channel
  // Privilege register (CCP, 0x0A00; GigE Vision 2.0 section 28: bit 0 exclusive, bit 1 control
  // access, 0 = no application holds the device). It tells "still our camera" apart from a
  // camera that answers but lost our control session (rebooted, or our heartbeat expired
  // there), which the Version register (0x0000) did not. To a gone camera this blocks for
  // Aravis's GVCP timeout x retries (5 x 500 ms in Debian's 0.8.26, not settable) and fails.
  enum class ProbeResult { kControl, kNoAnswer, kNoPrivilege };
  // errno of the stream thread's refused SCHED_FIFO (SourceConfig::rt_priority), 0 if none.
  int stream_rt_error() const { return stream_rt_error_.load(); }
  ProbeResult Probe();
  Result<std::string> ReadString(const std::string& feature);
  Result<double> ReadNumber(const std::string& feature);

 private:
  Status Configure(const AravisOptions& options, const SourceConfig& config);
  Status SetTrigger(const AravisOptions& options);
  Status SetGigE(const AravisOptions& options);
  Error Fail(const std::string& feature, const std::string& what) const;
  Status Check(const std::string& feature, GError* err) const;
  static void OnControlLost(void* device, void* self);
  static void OnStreamThread(void* self, ArvStreamCallbackType type, ArvBuffer* buffer);

  std::mutex mu_;  // feature access
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  unsigned long lost_handler_ = 0;
  std::atomic<bool> lost_{false};
  int stream_rt_priority_ = 0;  // SourceConfig::rt_priority for Aravis's stream thread; 0: none
  std::atomic<int> stream_rt_error_{0};  // errno of a refused SCHED_FIFO (stream thread)
  std::atomic<uint64_t> underruns_{0};
  std::atomic<uint64_t> live_underruns_{0};
  std::string camera_id_;  // the rig's name ("cam0")
  std::string device_id_;
  CameraPixels pixels_ = CameraPixels::kMono8;
  bool zero_copy_ = true;
};

}  // namespace mct::capture
