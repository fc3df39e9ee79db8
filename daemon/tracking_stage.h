// The tracker thread: groups per-camera detections into frame sets by trigger time
// (FrameSetAssembler), solves every configured object per set (MultiObjectTracker, paper eq. 26),
// publishes the poses, and predicts where each object's markers appear in the next frame for
// the detection threads' tracking mode.
// Ownership: borrows the input queue, the publisher and the prediction board (the Service owns
// them and outlives this stage); owns the assembler and the tracker. Each camera's detections
// are handed back to the input queue's spare pool once their frame set is solved, and each set
// back to the assembler: nothing is allocated per frame set (docs/daemon.md). A new calibration
// arrives through Replace() (any thread) and takes effect between two frame sets.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/source/frame_set_assembler.h"
#include "core/tracking/multi_tracker.h"
#include "daemon/bounded_queue.h"
#include "daemon/camera_healer.h"
#include "daemon/camera_health.h"
#include "daemon/frame_trace.h"
#include "daemon/latency_histogram.h"
#include "daemon/pipeline_types.h"
#include "daemon/prediction_routes.h"
#include "daemon/publisher.h"
#include "daemon/stats.h"
#include "mctrack/marker_predictions_t.hpp"

namespace mct::daemon {

class Recorder;

struct TrackingStageOptions {
  capture::FrameSetAssemblerOptions assembler;
  TrackerOptions tracker;
  bool publish_detections = false;
  // role fuse: daemon cameras from this index on are received from detection nodes; their
  // predictions are published for them (marker_predictions_t, with this node id). -1: none.
  int first_remote_camera = -1;
  std::string node_id;
  // The installed calibration's path: tracker.auto_heal writes the healed one next to it.
  std::string calibration_path;
  std::optional<int> rt_priority;  // SCHED_FIFO priority of the thread (tracker.rt_priority)
  // MCTRACKD_TEST_TRACE: a row per frame set (borrowed, outlives the stage), or null.
  FrameTrace* trace = nullptr;
  int64_t test_hang_after_ns = 0;  // > 0: fault injection, the thread hangs after this long
  // > 0: fault injection, the thread stalls once for test_stall_ns after test_stall_after_ns.
  int64_t test_stall_after_ns = 0;
  int64_t test_stall_ns = 0;
  // Tests: every pose record after it is published (tracker thread).
  std::function<void(const PoseRecord&)> test_on_pose;
};

// Counters the supervisor reads (status message, STATUS=, watchdog).
struct TrackingCounters {
  std::atomic<uint64_t> sets{0};
  std::atomic<uint64_t> sets_incomplete{0};
  std::atomic<int> objects_tracking{0};
  std::atomic<int64_t> heartbeat_ns{0};        // last loop iteration
  std::atomic<int64_t> last_set_ns{0};         // last frame set solved
  std::vector<std::atomic<uint64_t>> missing;  // per camera: sets without its frame
  std::vector<std::atomic<uint64_t>> late;     // per camera: frames no set could take (late)
  // Per camera, since the status last took them (TakeSkew): its frame time minus its set's.
  struct SkewWindow {
    std::atomic<int64_t> sum_ns{0};
    std::atomic<int64_t> max_abs_ns{0};
    std::atomic<int32_t> sets{0};
  };
  std::vector<SkewWindow> skew;
  std::atomic<uint64_t> frames_replaced{0};  // nearest grouping: a camera's nearer frame won
  explicit TrackingCounters(int cameras) : missing(cameras), late(cameras), skew(cameras) {}
};

// One camera's skew over a status period (TrackingStage::TakeSkew).
struct SkewStats {
  int32_t sets = 0;
  double mean_ms = 0.0;
  double max_abs_ms = 0.0;
};

struct SetLatency {
  LatencyHistogram from_first_arrival, from_last_arrival, arrival_spread;
};

class TrackingStage {
 public:
  // The snapshot's calibration holds only the tracked objects. Error if the tracker rejects it.
  static Result<std::unique_ptr<TrackingStage>> Create(const TrackingStageOptions& options,
                                                       std::shared_ptr<const RigSnapshot> rig,
                                                       BoundedQueue<CameraDetections>* in,
                                                       Publisher* publisher,
                                                       PredictionBoard* predictions);
  ~TrackingStage();
  // Before Start(): every assembled set is also offered to the recorder (borrowed, may be null).
  void SetRecorder(Recorder* recorder) { recorder_ = recorder; }
  // Before Start(), lcm.predictions_per_node: who sends each received camera (r = 0 is
  // first_remote_camera; borrowed); its predictions go to that node's URL. None: one URL.
  void SetCameraNodes(const CameraNodes* nodes);
  void Start();
  void Stop();  // joins

  // Validates a new calibration for this stage (tracker options, objects); on success it is
  // used from the next frame set on and OK is returned, otherwise nothing changes.
  Status Replace(std::shared_ptr<const RigSnapshot> rig);
  std::shared_ptr<const RigSnapshot> snapshot() const;
  // Bumped by every successful Replace (after it): DetectionWorkerOptions::snapshot_version.
  uint64_t rig_version() const { return rig_version_.load(std::memory_order_acquire); }

  const TrackingCounters& counters() const { return counters_; }
  RollingStats& solve_us() { return solve_us_; }
  // Over the whole run, per published pose: the set's first frame arrival -> publish; and for
  // complete sets only, last frame arrival -> publish and the spread of arrivals within the set
  // (last - first). Read after Stop().
  const SetLatency& latency() const { return latency_; }
  uint64_t late_items() const { return late_items_.load(std::memory_order_relaxed); }
  // Camera k's skew since the last call (supervisor thread; the window restarts).
  SkewStats TakeSkew(int k);
  capture::FrameSetGrouping grouping() const { return options_.assembler.grouping; }
  // Bumped-camera detection for the status line ("" when no camera is suspect); any thread.
  std::string CameraHealthText() const { return health_->StatusText(); }
  // Whether frame sets wait for daemon camera k (any thread; the tracker thread applies it before
  // its next item): false for a received camera whose node is gone or refused, so that every set
  // does not wait frame_sets.deadline_ms for it (docs/scale-out.md); true again when it is back.
  void SetCameraExpected(int k, bool expected);
  // Frame sets the assembler made because none was handed back in time; read after Stop().
  uint64_t sets_allocated() const { return assembler_.counters().sets_allocated; }

 private:
  TrackingStage(const TrackingStageOptions& options, int num_cameras);
  void Run();
  void ProcessSet(capture::AssembledSet<CameraDetections>& set);
  void Predict();
  int64_t NextFrameAfter(int64_t t_ns, int64_t now_ns) const;
  // Reload (Replace): the sets in flight were detected with the previous calibration's
  // predictions and hypotheses (an object the new one adds was not searched for, only found
  // where a background search put a region): they stay on the previous tracker, whose poses
  // they are. The new tracker starts, cold as at start, on the first set all of whose frames
  // were detected under the new calibration (CameraDetections::rig_generation), which the
  // detection threads search in full (PredictionBoard: no prediction of another calibration).
  bool DetectedUnderPending(const capture::AssembledSet<CameraDetections>& set) const;
  void SwitchRig();
  static constexpr int64_t kMaxSwitchWaitNs = 1'000'000'000;
  bool switch_pending_ = false;  // tracker thread
  int64_t switch_since_ns_ = 0;
  static void RecordSkew(TrackingCounters::SkewWindow* w, int64_t skew_ns);
  void MaybeHang();
  bool stalled_ = false;  // the one test stall happened

  TrackingStageOptions options_;
  BoundedQueue<CameraDetections>* in_ = nullptr;
  Publisher* publisher_ = nullptr;
  PredictionBoard* predictions_ = nullptr;
  Recorder* recorder_ = nullptr;
  capture::FrameSetAssembler<CameraDetections> assembler_;
  std::vector<std::atomic<bool>> expected_;  // per camera, SetCameraExpected()
  std::atomic<bool> expected_changed_{false};

  mutable std::mutex rig_mu_;  // guards rig_ / pending_
  std::shared_ptr<const RigSnapshot> rig_;
  std::atomic<uint64_t> rig_version_{0};
  std::unique_ptr<MultiObjectTracker> pending_tracker_;
  std::shared_ptr<const RigSnapshot> pending_rig_;
  std::unique_ptr<MultiObjectTracker> tracker_;  // tracker thread only
  std::unique_ptr<CameraHealthReporter> health_;
  std::unique_ptr<CameraHealer> healer_;  // tracker.auto_heal, else null
  std::shared_ptr<const RigSnapshot> active_rig_;

  // Per-set buffers, sized once.
  std::vector<capture::AssembledSet<CameraDetections>> sets_;
  std::vector<std::vector<MarkerObservation>> per_camera_;  // calibration camera order
  std::vector<std::vector<std::optional<MarkerPoseHypotheses>>> per_camera_hypotheses_;
  std::vector<TrackSummary> summaries_;
  std::vector<Rigid3d> last_pose_;
  std::vector<std::string> camera_ids_;
  std::vector<int> marker_ids_;
  std::vector<int> used_cameras_;  // calibration camera indices of the accepted solve
  std::vector<PredictedQuad> quads_;
  mctrack::marker_predictions_t prediction_message_;  // reused (remote cameras)
  std::unique_ptr<PredictionRoutes> routes_;          // SetCameraNodes, else null
  std::vector<int64_t> camera_offset_ns_;  // calibration camera order: frame time - set time
  std::vector<int64_t> next_frame_ns_;     // daemon camera order: expected next frame time

  TrackingCounters counters_;
  RollingStats solve_us_;
  SetLatency latency_;
  std::atomic<uint64_t> late_items_{0};
  std::atomic<bool> quit_{false};
  int64_t start_ns_ = 0;
  std::thread thread_;
};

}  // namespace mct::daemon
