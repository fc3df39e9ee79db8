// Camera source interface shared by every backend (sim, replay; later Aravis, V4L2, libcamera).
// All times are CLOCK_MONOTONIC ns. Lifecycle (anything else returns an Error, state unchanged):
//
//   closed --Configure--> configured --Start--> streaming --Stop--> stopping --> configured
//   configured --Configure--> configured (reconfigure; refused while frame handles are held)
//   streaming --(backend fault / watchdog: no frame for stall_timeout_ns)--> error
//   error --Stop--> stopping --> configured        configured|error --Close--> closed
//   streaming --Close--> stopping --> closed
//
// Ownership: the source owns its FramePool; consumers borrow it through frames() and receive
// FrameHandles (move-only leases, see frame_pool.h). Capture callbacks / backend threads do O(1)
// work per frame (copy into a pool buffer, stamp, Push) and never wait for the consumer.
// Entering `error` or `stopping` stops the pool, which wakes a consumer blocked in Pop().
// Control calls (Configure/Start/Stop/Close) are serialised; call them from one control thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "capture/source/frame_pool.h"
#include "core/base/clock.h"
#include "core/base/result.h"

namespace mct::capture {

enum class SourceState { kClosed, kConfigured, kStreaming, kStopping, kError };
std::string_view SourceStateName(SourceState state);

struct SourceConfig {
  std::string camera_id;  // e.g. "cam0"
  int camera_index = 0;   // position in the rig
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kMono8;
  FramePoolOptions pool;                     // buffers allocated once, at Configure
  int64_t stall_timeout_ns = 1'000'000'000;  // watchdog; <= 0 disables it
  // SCHED_FIFO priority of the backend's own threads on the frame's path (Aravis: capture and
  // software trigger; sim: capture and the rig's trigger thread, at the highest of its cameras';
  // cameras[i].rt_priority); unset: SCHED_OTHER. A refusal is a notice.
  std::optional<int> rt_priority;
  bool Check(std::string* why = nullptr) const;
};

struct SourceCounters {
  uint64_t frames_captured = 0;   // frames the backend produced (before pool drops)
  uint64_t trigger_overruns = 0;  // triggers ignored because the camera was still busy
  uint64_t frames_skipped = 0;    // recorded frames that could not be used (replay: bad image)
  uint64_t frames_lost = 0;  // frames a camera sent that never arrived whole (id gaps, packets)
  PoolCounters pool;
};

class CameraSource {
 public:
  CameraSource() = default;
  // Derived classes must call Shutdown() in their own destructor (their threads use their
  // members, which are gone by the time this destructor runs).
  virtual ~CameraSource() = default;
  CameraSource(const CameraSource&) = delete;
  CameraSource& operator=(const CameraSource&) = delete;

  Status Configure(const SourceConfig& config);
  Status Start();
  Status Stop();
  Status Close();

  SourceState state() const { return state_.load(std::memory_order_acquire); }
  std::string error_message() const;  // why the source entered `error` (empty otherwise)
  SourceCounters counters() const;
  // Warnings raised by the backend since the last call ("camera 'cam1': FILE: ... skipped"),
  // for the owner's log; at most kMaxNotices are kept between calls.
  std::vector<std::string> TakeNotices();
  static constexpr size_t kMaxNotices = 64;
  // Streaming with no frame expected now (a hardware trigger that does not fire while the
  // camera answers on its control channel): why, for the status line; empty otherwise.
  std::string waiting() const;
  // When the backend last confirmed that wait (CLOCK_MONOTONIC ns); 0 when not waiting. The
  // service excuses missing frame sets only while this stays recent (a hung backend does not).
  int64_t waiting_confirmed_ns() const { return waiting_ns_.load(std::memory_order_relaxed); }
  const SourceConfig& config() const { return config_; }
  // Consumer side: Pop() frames from here. Borrowed; valid while the source lives.
  FramePool& frames() { return pool_; }

  // Watchdog: enters `error` when streaming and no frame was delivered for stall_timeout_ns
  // (since Start or the last frame). Called periodically by whoever drives the source (the sim
  // rig's trigger thread; a real backend's own loop). Returns true if the source is in error.
  bool CheckStall(int64_t now_ns);
  // A triggering driver's watchdog (the sim rig): the silence counts from owed_since_ns, when
  // the oldest trigger not yet answered by a frame was sent, so that the host waking the trigger
  // thread late (an overloaded machine sends no trigger meanwhile) is not blamed on the camera.
  bool CheckStall(int64_t now_ns, int64_t owed_since_ns);
  int64_t last_frame_ns() const { return last_frame_ns_.load(std::memory_order_relaxed); }

 protected:
  // Hooks run under the control lock. OnConfigure: after the pool is allocated (preload etc.).
  // OnStart: start the backend (threads); on failure the state stays `configured`.
  // OnStop: stop and join the backend; must not fail (the pool is already stopped).
  virtual Status OnConfigure(const SourceConfig& config) = 0;
  virtual Status OnStart() = 0;
  virtual void OnStop() = 0;

  // Backend side, any thread: a fault (camera lost, bad image) -> `error` (if streaming).
  void ReportError(const std::string& why);
  // Backend side, one thread: stamps arrival, counts, queues the frame, feeds the watchdog.
  void Deliver(FrameHandle frame);
  void CountCaptured() { captured_.fetch_add(1, std::memory_order_relaxed); }
  void CountTriggerOverrun() { overruns_.fetch_add(1, std::memory_order_relaxed); }
  void CountLost(uint64_t n) { lost_.fetch_add(n, std::memory_order_relaxed); }
  // Backend side, any thread: one frame could not be used and is skipped (counted); a non-empty
  // `notice` is queued for TakeNotices (name each bad file once, not on every loop).
  void ReportSkippedFrame(const std::string& notice);
  // Backend side, any thread: a warning for TakeNotices, nothing counted.
  void ReportNotice(const std::string& notice);
  // Backend side, any thread: streaming but no frame expected (`why`, confirmed at now_ns), or
  // frames expected again (empty `why`). Cleared by Start, Stop and entering `error`.
  void SetWaiting(const std::string& why, int64_t now_ns);
  // Stop (if streaming or in error) then Close; for derived destructors.
  void Shutdown();

  FramePool pool_;

 private:
  void StopLocked(SourceState final_state);

  mutable std::mutex control_mu_;  // serialises control calls
  mutable std::mutex error_mu_;
  std::atomic<SourceState> state_{SourceState::kClosed};
  SourceConfig config_;
  std::string error_message_;
  std::vector<std::string> notices_;  // under error_mu_
  std::string waiting_;               // under error_mu_
  std::atomic<int64_t> waiting_ns_{0};
  std::atomic<int64_t> last_frame_ns_{0};
  std::atomic<uint64_t> captured_{0};
  std::atomic<uint64_t> overruns_{0};
  std::atomic<uint64_t> skipped_{0};
  std::atomic<uint64_t> lost_{0};
};

}  // namespace mct::capture
