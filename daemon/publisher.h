// LCM output of the daemon: pose, detection and status messages (docs/lcm.md). Thread-safe: the
// tracker thread publishes poses and detections, the supervisor the status; one mutex
// serialises lcm_publish. Time stamps: monotonic ns in, utime (us since the Unix epoch) out,
// converted with the realtime-minus-monotonic offset read at publish time.
// No allocation per publish outside LCM: each message type has one instance reused under the
// mutex (its vectors and strings keep their capacity; lcm-gen encodes num_* elements, so the
// vectors only ever grow), encoded into one reused buffer and sent with the raw lcm_publish.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "config/lcm_config.h"
#include "core/base/result.h"
#include "core/tracking/tracker.h"
#include "daemon/pipeline_types.h"
#include "mctrack/camera_health_t.hpp"
#include "mctrack/camera_sync_t.hpp"
#include "mctrack/marker_detections_t.hpp"
#include "mctrack/marker_predictions_t.hpp"
#include "mctrack/node_detections_t.hpp"
#include "mctrack/node_status_t.hpp"
#include "mctrack/object_pose_t.hpp"
#include "mctrack/tracker_status_t.hpp"

namespace mct::daemon {

// Pose message content for one object of one frame set (the tracker's summary plus the lists
// and stamps it does not carry).
struct PoseRecord {
  const TrackSummary* summary = nullptr;
  const std::string* object_id = nullptr;
  int64_t frame_set_seq = 0;
  int64_t exposure_ns = 0;
  // Earliest host arrival of the set's frames; exposure_ns when none had an arrival stamp.
  int64_t arrival_ns = 0;
  int64_t detection_done_ns = 0;
  int64_t solve_done_ns = 0;
  const std::vector<std::string>* camera_ids = nullptr;  // cameras used
  const std::vector<int>* marker_ids = nullptr;          // markers used
  // Last published pose (kept in LOST messages, as docs/lcm.md says).
  const Rigid3d* last_pose = nullptr;
};

int64_t MonotonicToUnixUs(int64_t mono_ns);

// Every LCM instance of the service is opened here: at `url`, with a receive buffer of
// recv_buf_bytes when > 0 and the URL sets none (UdpmWithRecvBuf). The error names the setting
// and the URL as given: "KEY: cannot open LCM at 'URL' WHAT".
Result<std::unique_ptr<lcm::LCM>> OpenLcm(const std::string& key, const std::string& url,
                                          const std::string& what, int recv_buf_bytes = 0);

class Publisher {
 public:
  static Result<std::unique_ptr<Publisher>> Create(const LcmOptions& options);
  // Returns the publish stamp (monotonic ns), or -1 if LCM refused the message.
  int64_t PublishPose(const PoseRecord& record);
  void PublishDetections(const std::string& camera_id, const CameraDetections& detections);
  void PublishStatus(const mctrack::tracker_status_t& status);
  void PublishSync(const mctrack::camera_sync_t& sync);
  void PublishCameraHealth(const mctrack::camera_health_t& health);
  // Scale-out (docs/scale-out.md): on node_detections_channel_prefix + camera id, and on
  // node_status_channel. True if LCM took the message.
  bool PublishNodeDetections(const mctrack::node_detections_t& detections);
  void PublishNodeStatus(const mctrack::node_status_t& status);
  // On predictions_channel_prefix + camera id (role fuse, for each received camera), on
  // lcm.predictions_url.
  void PublishPredictions(const mctrack::marker_predictions_t& predictions);
  // lcm.predictions_per_node: the route to node `node_id`'s own URL, opened at the first call
  // for that node (its id -> a route, once per node; a URL that cannot be opened is journaled
  // once and each message to it counted failed); "": kNoRoute. The same route for the same id.
  int PredictionsRoute(const std::string& node_id);
  // ... and to that route (PredictionRoutes::kNoRoute: the camera's node is not heard yet,
  // nothing sent).
  void PublishPredictions(const mctrack::marker_predictions_t& predictions, int route);
  uint64_t failures() const;

 private:
  Publisher() = default;
  // Encodes m into buffer_ and publishes it on prefix + name over `to` (default: lcm.url);
  // under mu_. 0 or LCM's error.
  template <typename Message>
  int Send(const std::string& prefix, const std::string& name, const Message& m,
           lcm::LCM* to = nullptr);

  LcmOptions options_;
  std::unique_ptr<lcm::LCM> lcm_;  // lcm.url
  // lcm.node_detections_url and lcm.predictions_url when they differ from url (else null:
  // lcm_); nodes_lcm_ may serve both.
  std::unique_ptr<lcm::LCM> nodes_lcm_, predictions_lcm_;
  lcm::LCM* nodes_to_ = nullptr;
  lcm::LCM* predictions_to_ = nullptr;
  // predictions_per_node: node id -> route (an index into node_lcm_); each route's LCM on its
  // node's NodePredictionsUrl (null: did not open).
  std::map<std::string, int> node_routes_;
  std::vector<std::unique_ptr<lcm::LCM>> node_lcm_;
  mutable std::mutex mu_;
  uint64_t failures_ = 0;
  mctrack::object_pose_t pose_;  // the reused messages, channel name and buffer (under mu_)
  mctrack::marker_detections_t detections_;
  std::string channel_;
  std::vector<uint8_t> buffer_;
};

}  // namespace mct::daemon
