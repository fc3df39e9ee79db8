// `role: detect` (docs/scale-out.md): instead of the tracker thread, one thread takes each
// camera's detections off the detection queue and sends them as node_detections_t (one
// message per frame, also an empty one) for a fusion node; no frame sets, no tracker. The
// calibration snapshot (its id goes into every message, its cameras serve the detection
// threads) is replaced on reload like the tracker's.
// Ownership: borrows the queue and the publisher (the Service owns them and outlives this).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include "daemon/bounded_queue.h"
#include "daemon/frame_trace.h"
#include "daemon/pipeline_types.h"
#include "daemon/publisher.h"
#include "daemon/recorder.h"

#include "core/base/result.h"
#include "mctrack/marker_predictions_t.hpp"
#include "mctrack/node_detections_t.hpp"
#include "mctrack/node_status_t.hpp"

namespace mct::daemon {

struct DetectStageOptions {
  std::string node_id;
  // The fusion node's predictions for this node's cameras (marker_predictions_t on
  // predictions_prefix + camera id), written into the prediction board the detection threads
  // read: they keep their ROI tracking mode. Stale or missing ones: full frames (the
  // detection threads' own rule, detection_worker.h). Empty url: not subscribed.
  std::string url;
  std::string predictions_prefix;
  std::vector<std::string> camera_ids;  // daemon camera order
  // The fusion node's node_status_t (its calibration id, for FollowCalibration) on status_url
  // (lcm.url); "": not subscribed.
  std::string node_status_channel;
  std::string status_url;
  // Test hook (MCTRACKD_TEST_CLOCK_OFFSET_MS): added to every CLOCK_REALTIME stamp sent, as if
  // this host's clock were off by that much; 0 in production.
  int64_t test_clock_offset_ns = 0;
  // node.rt_priority: SCHED_FIFO priority of the sending thread, the predictions' listener
  // thread and LCM's receive thread under it (daemon/thread_settings.h); unset: SCHED_OTHER.
  std::optional<int> rt_priority;
  // MCTRACKD_TEST_TRACE: a row per message sent (borrowed, outlives the stage), or null.
  FrameTrace* trace = nullptr;
};

class DetectStage {
 public:
  // Error if LCM cannot be opened for the predictions.
  static Result<std::unique_ptr<DetectStage>> Create(const DetectStageOptions& options,
                                                     std::shared_ptr<const RigSnapshot> rig,
                                                     BoundedQueue<CameraDetections>* in,
                                                     Publisher* publisher,
                                                     PredictionBoard* predictions);
  ~DetectStage();
  void Start();
  void Stop();  // joins
  void Replace(std::shared_ptr<const RigSnapshot> rig);
  // `mctrack snapshot` on this node: every frame is offered to it (set before Start).
  void SetRecorder(Recorder* recorder) { recorder_ = recorder; }
  std::shared_ptr<const RigSnapshot> snapshot() const;
  // Bumped by every Replace (after it): DetectionWorkerOptions::snapshot_version.
  uint64_t rig_version() const { return rig_version_.load(std::memory_order_acquire); }
  int64_t heartbeat_ns() const { return heartbeat_ns_.load(std::memory_order_relaxed); }
  uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  uint64_t send_failures() const { return failures_.load(std::memory_order_relaxed); }
  int64_t last_sent_ns() const { return last_sent_ns_.load(std::memory_order_relaxed); }
  // Prediction messages used, and refused (another calibration, unknown camera, malformed).
  uint64_t predictions_used() const { return predictions_used_.load(std::memory_order_relaxed); }
  uint64_t predictions_refused() const {
    return predictions_refused_.load(std::memory_order_relaxed);
  }
  // Supervisor (node.follow_calibration_s, docs/scale-out.md "Installing a new calibration"):
  // true when the fusion node's calibration id (heard within 3 s) has differed from this
  // node's for follow_ns, and no such reload was asked for in the last 10 * follow_ns; *why
  // says so for the journal. The caller reloads the calibration file.
  bool FollowCalibration(int64_t now_ns, int64_t follow_ns, std::string* why);
  // The fusion node's view of this node, from its node_status_t (the entry of this node_id in
  // its peers), for this node's own status: `heard` false when no fusion node was heard in the
  // last 3 s or it does not list this node yet.
  struct FusionView {
    bool heard = false;
    std::string fusion_id, fusion_calibration_id;
    int8_t state = mctrack::node_status_t::PEER_OK;  // PEER_* as the fusion node sees this node
    int64_t received = 0, late = 0, refused = 0, lost = 0;
    int64_t heard_ns = 0;  // its node_status_t's arrival, monotonic
  };
  FusionView fusion_view(int64_t now_ns) const;
  // "fusion node F: REFUSED (calibration X is not its Y)", "... accepted", "no fusion node
  // heard": the status line's part about the fusion node.
  std::string FusionText(int64_t now_ns) const;

 private:
  DetectStage(const DetectStageOptions& options, std::shared_ptr<const RigSnapshot> rig,
              BoundedQueue<CameraDetections>* in, Publisher* publisher,
              PredictionBoard* predictions);
  void Run();
  void Listen();
  void OnPredictions(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void OnNodeStatus(const lcm::ReceiveBuffer* rbuf, const std::string& channel);

  DetectStageOptions options_;
  BoundedQueue<CameraDetections>* in_;
  Publisher* publisher_;
  Recorder* recorder_ = nullptr;
  mutable std::mutex rig_mu_;
  std::shared_ptr<const RigSnapshot> rig_;
  std::atomic<uint64_t> rig_version_{0};
  mctrack::node_detections_t message_;  // reused: its vectors keep their capacity
  PredictionBoard* predictions_;
  std::unique_ptr<lcm::LCM> lcm_;         // predictions in (the listener thread), or null
  std::unique_ptr<lcm::LCM> status_lcm_;  // node_status_t in, when not on lcm_'s URL
  mctrack::marker_predictions_t prediction_message_;
  std::vector<PredictedQuad> quads_;
  mctrack::node_status_t status_message_;  // decoded into (listener thread)
  mutable std::mutex fusion_mu_;           // the three below
  std::string fusion_id_, fusion_calibration_id_;
  int64_t fusion_heard_ns_ = 0;
  FusionView fusion_view_;  // heard = listed in the last node_status_t heard
  int64_t differ_since_ns_ = 0, follow_reload_ns_ = 0;  // supervisor only
  bool followed_ = false;
  std::atomic<uint64_t> predictions_used_{0};
  std::atomic<uint64_t> predictions_refused_{0};
  std::thread listener_;
  std::atomic<bool> quit_{false};
  std::atomic<int64_t> heartbeat_ns_{0};
  std::atomic<int64_t> last_sent_ns_{0};
  std::atomic<uint64_t> sent_{0};
  std::atomic<uint64_t> failures_{0};
  std::thread thread_;
};

}  // namespace mct::daemon
