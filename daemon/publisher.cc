#include "daemon/publisher.h"

#include <time.h>

#include <algorithm>
#include <cmath>

#include <spdlog/spdlog.h>

#include "capture/source/camera_source.h"
#include "daemon/prediction_routes.h"

namespace mct::daemon {

int64_t MonotonicToUnixUs(int64_t mono_ns) {
  timespec rt{}, mt{};
  clock_gettime(CLOCK_REALTIME, &rt);
  clock_gettime(CLOCK_MONOTONIC, &mt);
  const int64_t offset = (rt.tv_sec - mt.tv_sec) * 1'000'000'000LL + (rt.tv_nsec - mt.tv_nsec);
  return (mono_ns + offset) / 1000;
}

Result<std::unique_ptr<lcm::LCM>> OpenLcm(const std::string& key, const std::string& url,
                                          const std::string& what, int recv_buf_bytes) {
  auto l =
      std::make_unique<lcm::LCM>(recv_buf_bytes > 0 ? UdpmWithRecvBuf(url, recv_buf_bytes) : url);
  if (!l->good()) return MakeError(key + ": cannot open LCM at '" + url + "' " + what);
  return l;
}

Result<std::unique_ptr<Publisher>> Publisher::Create(const LcmOptions& options) {
  std::unique_ptr<Publisher> p(new Publisher());
  p->options_ = options;
  auto open = [](const std::string& key, const std::string& url,
                 std::unique_ptr<lcm::LCM>* out) -> Status {
    auto l = OpenLcm(key, url, "(bad URL, or no multicast route: see docs/lcm.md)");
    if (!l.ok()) return l.error();
    *out = std::move(*l);
    return OkStatus();
  };
  if (auto st = open("lcm.url", options.url, &p->lcm_); !st.ok()) return st.error();
  p->nodes_to_ = p->predictions_to_ = p->lcm_.get();
  if (options.NodeDetectionsUrl() != options.url) {
    if (auto st = open("lcm.node_detections_url", options.node_detections_url, &p->nodes_lcm_);
        !st.ok())
      return st.error();
    p->nodes_to_ = p->nodes_lcm_.get();
  }
  if (options.PredictionsUrl() == options.NodeDetectionsUrl()) {
    p->predictions_to_ = p->nodes_to_;
  } else if (options.PredictionsUrl() != options.url) {
    if (auto st = open("lcm.predictions_url", options.predictions_url, &p->predictions_lcm_);
        !st.ok())
      return st.error();
    p->predictions_to_ = p->predictions_lcm_.get();
  }
  return p;
}

uint64_t Publisher::failures() const {
  std::lock_guard<std::mutex> lock(mu_);
  return failures_;
}

template <typename Message>
int Publisher::Send(const std::string& prefix, const std::string& name, const Message& m,
                    lcm::LCM* to) {
  channel_.assign(prefix);
  channel_ += name;
  const int size = m.getEncodedSize();
  if (buffer_.size() < static_cast<size_t>(size)) buffer_.resize(size);  // the largest so far
  if (m.encode(buffer_.data(), 0, size) != size) return -1;
  return (to ? to : lcm_.get())->publish(channel_, buffer_.data(), static_cast<unsigned>(size));
}

namespace {

// dst[0, n) = src; dst keeps any longer tail (not encoded: the message's count says n).
void AssignStrings(const std::vector<std::string>& src, std::vector<std::string>* dst) {
  if (dst->size() < src.size()) dst->resize(src.size());
  std::copy(src.begin(), src.end(), dst->begin());
}

}  // namespace

int64_t Publisher::PublishPose(const PoseRecord& r) {
  const TrackSummary& s = *r.summary;
  std::lock_guard<std::mutex> lock(mu_);
  mctrack::object_pose_t& m = pose_;
  m.utime = MonotonicToUnixUs(r.exposure_ns);
  m.frame_set_seq = r.frame_set_seq;
  m.object_id = *r.object_id;
  // A pose leaves only if every number in it is finite (NaN never reaches a subscriber).
  const Rigid3d& pose = s.has_pose ? s.rig_from_object : *r.last_pose;
  Eigen::Quaterniond q = pose.rotation.normalized();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const bool finite = pose.translation.allFinite() && q.coeffs().allFinite() &&
                      s.covariance.allFinite() && std::isfinite(s.rms_px);
  const bool tracking = s.has_pose && finite;
  for (int i = 0; i < 3; ++i) m.rig_from_object_position[i] = finite ? pose.translation[i] : 0.0;
  const double qv[4] = {q.w(), q.x(), q.y(), q.z()};
  for (int i = 0; i < 4; ++i) m.rig_from_object_quaternion[i] = finite ? qv[i] : (i == 0);
  for (int i = 0; i < 36; ++i) m.covariance[i] = tracking ? s.covariance(i / 6, i % 6) : 0.0;
  m.rms_reprojection_px = tracking ? static_cast<float>(s.rms_px) : 0.0f;
  m.num_cameras = 0;
  m.num_markers = 0;
  if (tracking) {
    AssignStrings(*r.camera_ids, &m.camera_ids);
    m.marker_ids.assign(r.marker_ids->begin(), r.marker_ids->end());
    m.num_cameras = static_cast<int16_t>(r.camera_ids->size());
    m.num_markers = static_cast<int16_t>(r.marker_ids->size());
  }
  if (tracking)
    m.state = mctrack::object_pose_t::TRACKING;
  else if (s.state == TrackState::kSearching)
    m.state = mctrack::object_pose_t::SEARCHING;
  else
    m.state = mctrack::object_pose_t::LOST;
  m.exposure_mono_ns = r.exposure_ns;
  m.arrival_mono_ns = r.arrival_ns;
  m.detection_done_mono_ns = r.detection_done_ns;
  m.solve_done_mono_ns = r.solve_done_ns;
  m.publish_mono_ns = MonotonicNowNs();
  if (Send(options_.pose_channel_prefix, *r.object_id, m) != 0) {
    ++failures_;
    return -1;
  }
  return m.publish_mono_ns;
}

void Publisher::PublishDetections(const std::string& camera_id, const CameraDetections& d) {
  std::lock_guard<std::mutex> lock(mu_);
  mctrack::marker_detections_t& m = detections_;
  m.utime = MonotonicToUnixUs(d.trigger_ns);
  m.camera_id = camera_id;
  m.frame_seq = static_cast<int64_t>(d.sequence);
  m.exposure_mono_ns = d.trigger_ns;
  const size_t n = d.markers.size();
  m.num_markers = static_cast<int32_t>(n);
  m.marker_ids.resize(std::max(m.marker_ids.size(), n));  // grows only (see the header)
  if (m.corners.size() < n) m.corners.resize(n, std::vector<float>(8));
  for (size_t j = 0; j < n; ++j) {
    const MarkerObservation& o = d.markers[j];
    m.marker_ids[j] = o.id;
    for (int k = 0; k < 4; ++k) {
      m.corners[j][2 * k] = static_cast<float>(o.corners[k].x());
      m.corners[j][2 * k + 1] = static_cast<float>(o.corners[k].y());
    }
  }
  if (Send(options_.detections_channel_prefix, camera_id, m) != 0) ++failures_;
}

void Publisher::PublishStatus(const mctrack::tracker_status_t& status) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.status_channel, std::string(), status) != 0) ++failures_;
}

void Publisher::PublishSync(const mctrack::camera_sync_t& sync) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.sync_channel, std::string(), sync) != 0) ++failures_;
}

void Publisher::PublishCameraHealth(const mctrack::camera_health_t& health) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.camera_health_channel, std::string(), health) != 0) ++failures_;
}

bool Publisher::PublishNodeDetections(const mctrack::node_detections_t& detections) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.node_detections_channel_prefix, detections.camera_id, detections, nodes_to_) ==
      0)
    return true;
  ++failures_;
  return false;
}

void Publisher::PublishNodeStatus(const mctrack::node_status_t& status) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.node_status_channel, std::string(), status) != 0) ++failures_;
}

void Publisher::PublishPredictions(const mctrack::marker_predictions_t& predictions) {
  std::lock_guard<std::mutex> lock(mu_);
  if (Send(options_.predictions_channel_prefix, predictions.camera_id, predictions,
           predictions_to_) != 0)
    ++failures_;
}

int Publisher::PredictionsRoute(const std::string& node_id) {
  if (node_id.empty()) return PredictionRoutes::kNoRoute;
  std::lock_guard<std::mutex> lock(mu_);
  if (auto it = node_routes_.find(node_id); it != node_routes_.end()) return it->second;
  // Once per node: a send socket, no receive thread.
  const std::string url = options_.NodePredictionsUrl(node_id);
  auto l = OpenLcm("lcm.predictions_per_node", url, "for node " + node_id);
  if (l.ok())
    spdlog::info("predictions for node {} on {} (lcm.predictions_per_node)", node_id, url);
  else
    spdlog::error("{}", l.error().message);
  node_lcm_.push_back(l.ok() ? std::move(*l) : nullptr);
  const int route = static_cast<int>(node_lcm_.size()) - 1;
  node_routes_.emplace(node_id, route);
  return route;
}

void Publisher::PublishPredictions(const mctrack::marker_predictions_t& predictions, int route) {
  if (route < 0) return;  // no node sends this camera (yet): nobody to tell
  std::lock_guard<std::mutex> lock(mu_);
  lcm::LCM* to = route < static_cast<int>(node_lcm_.size()) ? node_lcm_[route].get() : nullptr;
  if (!to || Send(options_.predictions_channel_prefix, predictions.camera_id, predictions, to) != 0)
    ++failures_;
}

}  // namespace mct::daemon
