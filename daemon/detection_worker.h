// One detection thread per camera: pops frames from the camera's pool, detects markers (full
// frame, or around the tracker's predictions in tracking mode), hands the detections to the
// tracker thread. The frame buffer goes back to the pool as soon as detection is done; the
// detections' storage comes from the queue's spare pool (the tracker thread hands it back).
// With a Discovery, the periodic and on-loss full frames run in the background (discovery.h)
// and the markers it finds are searched as extra regions in the next frame.
// Ownership: the worker borrows the source, the output queue, the prediction board, the
// discovery (may be null), the detection gate and the snapshot holder; all outlive it (the Service
// owns them and joins the worker first).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <thread>

#include "capture/source/camera_source.h"
#include "core/markers/roi_detector.h"
#include "daemon/bounded_queue.h"
#include "daemon/detection_gate.h"
#include "daemon/discovery.h"
#include "daemon/pipeline_types.h"
#include "daemon/stats.h"

namespace mct::daemon {

class Recorder;

struct DetectionWorkerOptions {
  int camera = 0;  // daemon camera index
  // markers.edge_lines.response_gamma: the camera's response at start. Unless response_gamma
  // (the config's cameras[i].response_gamma) fixes it, it follows the calibration: a reloaded
  // calibration with another cameras[].response_gamma rebuilds the detector (once per reload).
  MarkerDetectorOptions markers;
  std::optional<double> response_gamma;
  // full_frame_every_n, refine_tracked; full_frame_phase staggers the cameras' periodic full
  // frames. Create() sets defer_full_frame (a discovery is given) and, without roi_search, n = 1.
  TrackingDetectorOptions tracking;
  bool roi_search = true;
  // A prediction made for a frame more than 1.5 periods away is late (the tracker is behind):
  // its regions are grown with the gap; beyond max_late_periods it is not used (full frame).
  int64_t frame_period_ns = 33'333'333;
  double max_late_periods = 6.0;
  // > 0 (role detect: frame_sets.deadline_ms): a frame older than this when its detection
  // would start is dropped, not detected. Its detections would reach the fusion node after
  // its frame set went out (counted late there, never used), and detecting it keeps this
  // node behind the fusion node's predictions, which are then too old to use, so it searches
  // full frames and falls further behind (docs/benchmarks.md, "Where the detection node's
  // time goes").
  int64_t max_frame_age_ns = 0;
  std::optional<int> cpu;
  std::optional<int> rt_priority;
  // When set: a counter the snapshot's owner bumps on every replacement; the thread then calls
  // the snapshot function (a mutex shared by every camera's thread, taken at the same moment
  // after each trigger: on SCHED_FIFO threads a contended lock costs the waiter a whole other
  // detection) only when it changed, and keeps its copy otherwise. Unset: once per frame.
  std::function<uint64_t()> snapshot_version;
};

class DetectionWorker {
 public:
  using SnapshotFn = std::function<std::shared_ptr<const RigSnapshot>()>;
  // Error if the detector options are bad.
  static Result<std::unique_ptr<DetectionWorker>> Create(
      const DetectionWorkerOptions& options, capture::CameraSource* source,
      BoundedQueue<CameraDetections>* out, const PredictionBoard* predictions, Discovery* discovery,
      SnapshotFn snapshot, DetectionGate* gate, const Recorder* recorder = nullptr);
  ~DetectionWorker();
  void Start();
  void Stop();  // joins

  // Supervisor: monotonic time of the last loop iteration (liveness) and of the last frame.
  int64_t heartbeat_ns() const { return heartbeat_ns_.load(std::memory_order_relaxed); }
  int64_t last_frame_ns() const { return last_frame_ns_.load(std::memory_order_relaxed); }
  uint64_t frames() const { return frames_.load(std::memory_order_relaxed); }
  // Full frames searched on this thread (no predictions, or inline periodic / on-loss).
  uint64_t full_frames() const { return full_frames_.load(std::memory_order_relaxed); }
  // Full frames handed to the discovery (background), and markers it found that were then
  // searched here as extra regions.
  uint64_t background_requests() const { return background_.load(std::memory_order_relaxed); }
  uint64_t discovered() const { return discovered_.load(std::memory_order_relaxed); }
  // Frames searched with a late prediction's grown regions (see max_late_periods).
  uint64_t late_predictions() const { return late_predictions_.load(std::memory_order_relaxed); }
  // Frames searched in full because the prediction was more than max_late_periods away.
  uint64_t old_predictions() const { return old_predictions_.load(std::memory_order_relaxed); }
  // Frames dropped as older than max_frame_age_ns.
  uint64_t stale_frames() const { return stale_.load(std::memory_order_relaxed); }
  // Predicted markers refined in place (refine_tracked) / found by a region search (the latter
  // includes the background finds searched as extra regions, also counted by discovered()).
  uint64_t refined() const { return refined_.load(std::memory_order_relaxed); }
  uint64_t region_found() const { return region_found_.load(std::memory_order_relaxed); }
  RollingStats& detection_ms() { return detection_ms_; }

 private:
  DetectionWorker() = default;
  void Run();
  void AddDiscovered(int64_t trigger_ns);
  // The board's prediction for this camera if made with `rig`'s calibration, or with the one
  // before it whose predictions place its regions (then returns true).
  bool ReadPredictions(int64_t trigger_ns, const RigSnapshot& rig);
  void SolveUnpredicted(const RigSnapshot& rig, const Camera& camera, size_t predicted,
                        CameraDetections* item) const;
  // A new snapshot's response for this camera (options_.response_gamma unset).
  void FollowResponse(const RigSnapshot& rig);

  DetectionWorkerOptions options_;
  capture::CameraSource* source_ = nullptr;
  BoundedQueue<CameraDetections>* out_ = nullptr;
  const PredictionBoard* predictions_ = nullptr;
  Discovery* discovery_ = nullptr;
  SnapshotFn snapshot_;
  SnapshotCache rig_;  // options_.snapshot_version
  std::shared_ptr<const RigSnapshot> Snapshot();
  std::unique_ptr<TrackingDetector> detector_;
  TrackingDetectorOptions tracking_options_;  // what detector_ was made with
  double response_gamma_ = 1.0;               // ... and its response
  uint64_t response_generation_ = 0;          // the snapshot it was last compared with
  std::vector<PredictedQuad> quads_;
  std::vector<MarkerObservation> found_;  // the last discovery result
  std::atomic<bool> quit_{false};
  std::atomic<int64_t> heartbeat_ns_{0};
  std::atomic<int64_t> last_frame_ns_{0};
  std::atomic<uint64_t> frames_{0};
  std::atomic<uint64_t> full_frames_{0};
  std::atomic<uint64_t> background_{0};
  std::atomic<uint64_t> discovered_{0};
  std::atomic<uint64_t> late_predictions_{0};
  std::atomic<uint64_t> stale_{0};
  std::atomic<uint64_t> old_predictions_{0};
  DetectionGate* gate_ = nullptr;       // borrowed: caps concurrent detections
  const Recorder* recorder_ = nullptr;  // borrowed, may be null: wants image copies
  std::atomic<uint64_t> refined_{0};
  std::atomic<uint64_t> region_found_{0};
  RollingStats detection_ms_;
  std::thread thread_;
};

}  // namespace mct::daemon
