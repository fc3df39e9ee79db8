// Background full-frame marker search ("discovery") for tracking mode. A detection thread
// searches only around predicted markers on the latency path; when a full frame is due
// (periodic, or a predicted marker lost) it hands a copy of that image here, and one
// low-priority (SCHED_IDLE) thread searches the whole image. What it finds comes back to that
// camera's detection thread, which adds the markers nobody predicted as regions to search in
// its next frame; from there the tracker picks them up. A full frame thus never delays a pose.
// Drop policy: one slot per camera; a request while the camera's previous search is still
// pending or running is dropped and counted (the next due frame asks again).
// Ownership: Discovery owns its image copies; the rig snapshot of a request is held until the
// search is done so that a reload cannot free the camera model under it.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "core/base/result.h"
#include "core/markers/detector.h"
#include "daemon/periodic_worker.h"
#include "daemon/pipeline_types.h"
#include "daemon/stats.h"

namespace mct::daemon {

class Discovery {
 public:
  // image_sizes[k]: camera k's frame size, so that the copies are allocated here, once.
  static Result<std::unique_ptr<Discovery>> Create(const MarkerDetectorOptions& markers,
                                                   const std::vector<cv::Size>& image_sizes);
  ~Discovery();
  void Start();
  void Stop();  // joins; pending requests are abandoned

  // Camera k's detection thread only. Copies gray if k's slot is free; false: busy (dropped).
  bool Submit(int camera, const cv::Mat& gray, std::shared_ptr<const RigSnapshot> rig,
              int64_t trigger_ns);
  // Camera k's detection thread only. If k's last search finished: *out = its markers (capacity
  // reused), *trigger_ns = the searched frame's trigger, the slot is free again; true.
  bool TakeResult(int camera, std::vector<MarkerObservation>* out, int64_t* trigger_ns);

  uint64_t searches() const { return searches_.load(std::memory_order_relaxed); }
  uint64_t dropped(int camera) const;
  RollingStats& search_ms() { return search_ms_; }

 private:
  enum State : int { kIdle, kPending, kRunning, kDone };
  struct Slot {
    std::atomic<int> state{kIdle};
    cv::Mat image;
    std::shared_ptr<const RigSnapshot> rig;
    int64_t trigger_ns = 0;
    std::vector<MarkerObservation> found;
    std::atomic<uint64_t> dropped{0};
  };
  Discovery() = default;
  void Run();         // the discovery thread's, per wake-up: searches the pending slots
  int NextPending();  // a pending slot, round-robin after the last one served; -1: none

  std::unique_ptr<MarkerDetector> detector_;  // used by the discovery thread only
  std::vector<std::unique_ptr<Slot>> slots_;
  int last_served_ = -1;
  std::atomic<uint64_t> searches_{0};
  RollingStats search_ms_;
  PeriodicWorker worker_;  // woken per submitted frame; last: stopped before the slots go
};

}  // namespace mct::daemon
