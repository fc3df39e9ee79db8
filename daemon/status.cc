#include "daemon/status.h"

#include <fmt/format.h>

#include "capture/source/camera_source.h"
#include "mctrack/camera_sync_t.hpp"
#include "mctrack/node_status_t.hpp"
#include "mctrack/tracker_status_t.hpp"

namespace mct::daemon {

StatusReporter::StatusReporter(const DaemonOptions* options, CameraGroup* cameras,
                               TrackingStage* tracking,
                               const std::vector<std::unique_ptr<DetectionWorker>>* workers,
                               const BoundedQueue<CameraDetections>* detections,
                               Publisher* publisher, const DetectStage* detect,
                               NodeReceiver* receiver)
    : options_(options),
      cameras_(cameras),
      tracking_(tracking),
      workers_(workers),
      detections_(detections),
      publisher_(publisher),
      detect_(detect),
      receiver_(receiver),
      last_frames_(cameras->num_cameras() + (receiver ? receiver->num_cameras() : 0), 0) {}

bool StatusReporter::AllStreaming() const {
  for (int k = 0; k < cameras_->num_cameras(); ++k)
    if (cameras_->camera(k).state() != capture::SourceState::kStreaming || cameras_->restarting(k))
      return false;
  const int64_t now = MonotonicNowNs();
  for (int r = 0; receiver_ && r < receiver_->num_cameras(); ++r)
    if (!receiver_->camera(r, now).alive) return false;
  return true;
}

bool StatusReporter::AllWaiting(int64_t now_ns) const {
  const int n = cameras_->num_cameras();
  for (int k = 0; k < n; ++k) {
    const int64_t confirmed = cameras_->camera(k).waiting_confirmed_ns();
    if (confirmed == 0 || now_ns - confirmed > 3'000'000'000) return false;
  }
  return n > 0;
}

// The status line's "; cam0 waiting for trigger on Line0: no frame for 12.0 s" (empty if none).
static std::string WaitingText(CameraGroup* cameras) {
  std::string s;
  for (int k = 0; k < cameras->num_cameras(); ++k)
    if (std::string w = cameras->camera(k).waiting(); !w.empty())
      s += "; " + cameras->camera(k).config().camera_id + " " + w;
  return s;
}

std::vector<uint64_t> StatusReporter::LateFrames() const {
  std::vector<uint64_t> late(last_frames_.size(), 0);
  if (tracking_)
    for (size_t k = 0; k < late.size(); ++k) late[k] = tracking_->counters().late[k].load();
  return late;
}

void StatusReporter::Supervise(int64_t now_ns) {
  if (!receiver_) return;
  nodes_text_ = receiver_->Supervise(now_ns, LateFrames());
  // A camera whose node is gone or refused: the sets stop waiting for it (and wait again when
  // it is back).
  if (tracking_)
    for (int r = 0; r < receiver_->num_cameras(); ++r)
      tracking_->SetCameraExpected(receiver_->first_camera() + r,
                                   receiver_->camera(r, now_ns).alive);
}

mctrack::camera_status_t StatusReporter::LocalCamera(int k, double period_s, int* queued_frames) {
  capture::CameraSource& src = cameras_->camera(k);
  DetectionWorker& w = *(*workers_)[k];
  mctrack::camera_status_t c;
  c.camera_id = src.config().camera_id;
  const capture::SourceState st = src.state();
  // A background re-arm follows an error, and its camera is `streaming` while it reopens: ERROR.
  c.state = st == capture::SourceState::kError || cameras_->restarting(k)
                ? mctrack::camera_status_t::ERROR
            : st == capture::SourceState::kStreaming ? mctrack::camera_status_t::OK
                                                     : mctrack::camera_status_t::STOPPED;
  const uint64_t frames = w.frames();
  c.fps = static_cast<float>((frames - last_frames_[k]) / period_s);
  last_frames_[k] = frames;
  const capture::SourceCounters sc = src.counters();
  c.frames = static_cast<int64_t>(sc.frames_captured);
  c.drops = static_cast<int64_t>(sc.pool.dropped_oldest + sc.pool.no_free_buffer +
                                 sc.trigger_overruns + sc.frames_lost);
  c.late_frames = tracking_ ? static_cast<int64_t>(tracking_->counters().missing[k].load()) : 0;
  const auto det = w.detection_ms().TakeWindow();
  c.detection_ms_p50 = static_cast<float>(det.p50);
  c.detection_ms_p99 = static_cast<float>(det.p99);
  *queued_frames += src.frames().queued();
  return c;
}

// role detect: node_status_t with this node's cameras; no frame sets, no tracker.
std::string StatusReporter::PublishDetectNode(double period_s) {
  mctrack::node_status_t m;
  m.utime = MonotonicToUnixUs(MonotonicNowNs());
  m.node_id = options_->node_id;
  m.role = mctrack::node_status_t::DETECT;
  m.calibration_id = detect_->snapshot()->calibration_id;
  int queued = 0, streaming = 0;
  for (int k = 0; k < cameras_->num_cameras(); ++k) {
    m.cameras.push_back(LocalCamera(k, period_s, &queued));
    streaming += m.cameras.back().state == mctrack::camera_status_t::OK;
  }
  m.num_cameras = static_cast<int16_t>(m.cameras.size());
  m.messages_sent = static_cast<int64_t>(detect_->sent());
  m.send_failures = static_cast<int64_t>(detect_->send_failures());
  // Its one peer: the fusion node, with the fusion node's verdict on this node (PEER_REFUSED:
  // its cameras stream, but their detections are not used; docs/lcm.md).
  const int64_t now = MonotonicNowNs();
  const DetectStage::FusionView f = detect_->fusion_view(now);
  m.num_peers = f.heard ? 1 : 0;
  if (f.heard) {
    m.peer_ids = {f.fusion_id};
    m.peer_state = {f.state};
    m.peer_calibration_ids = {f.fusion_calibration_id};
    m.peer_cameras = {""};
    m.peer_received = {f.received};
    m.peer_late = {f.late};
    m.peer_refused = {f.refused};
    m.peer_lost = {f.lost};
    m.peer_silent_ms = {static_cast<float>((now - f.heard_ns) * 1e-6)};
    m.peer_delay_ms_min = {0.0f};
  }
  publisher_->PublishNodeStatus(m);
  return fmt::format(
      "detection node {}: {}/{} cameras streaming; {} detection messages sent ({} refused by "
      "LCM); calibration {}{}{}",
      m.node_id, streaming, m.num_cameras, m.messages_sent, m.send_failures,
      m.calibration_id.substr(0, 8), detect_->FusionText(now), WaitingText(cameras_));
}

std::string StatusReporter::Publish(int64_t period_ns) {
  const double period_s = period_ns * 1e-9;
  if (!tracking_) return PublishDetectNode(period_s);
  mctrack::tracker_status_t m;
  m.utime = MonotonicToUnixUs(MonotonicNowNs());
  m.calibration_id = tracking_->snapshot()->calibration_id;
  const auto solve = tracking_->solve_us().TakeWindow();
  m.solve_us_p50 = static_cast<float>(solve.p50);
  m.solve_us_p99 = static_cast<float>(solve.p99);
  const auto& tc = tracking_->counters();
  int streaming = 0;
  int queued_frames = 0;
  mctrack::camera_sync_t sync;
  sync.grouping = tracking_->grouping() == capture::FrameSetGrouping::kNearest
                      ? mctrack::camera_sync_t::NEAREST
                      : mctrack::camera_sync_t::TRIGGER;
  const int n_local = cameras_->num_cameras();
  for (int k = 0; k < n_local; ++k) m.cameras.push_back(LocalCamera(k, period_s, &queued_frames));
  // Received cameras: OK while their node is heard (ERROR = gone or refused), frames = the
  // messages received, drops = frame_seq gaps; detection time is the node's (node_status_t).
  const int64_t now = MonotonicNowNs();
  for (int r = 0; receiver_ && r < receiver_->num_cameras(); ++r) {
    const int k = n_local + r;
    const NodeReceiver::CameraView v = receiver_->camera(r, now);
    mctrack::camera_status_t c;
    c.camera_id = options_->fuse.cameras[r];
    c.state = v.alive ? mctrack::camera_status_t::OK : mctrack::camera_status_t::ERROR;
    c.fps = static_cast<float>((v.received - last_frames_[k]) / period_s);
    last_frames_[k] = v.received;
    c.frames = static_cast<int64_t>(v.received);
    c.drops = static_cast<int64_t>(v.lost);
    c.late_frames = static_cast<int64_t>(tc.missing[k].load());
    c.detection_ms_p50 = c.detection_ms_p99 = 0.0f;
    m.cameras.push_back(c);
  }
  std::string skews;  // the status line's "cam0 +0.0 cam1 +5.1" (mean skew, ms)
  for (size_t k = 0; k < m.cameras.size(); ++k) {
    const mctrack::camera_status_t& c = m.cameras[k];
    streaming += c.state == mctrack::camera_status_t::OK;
    const SkewStats sk = tracking_->TakeSkew(static_cast<int>(k));
    sync.camera_ids.push_back(c.camera_id);
    sync.sets.push_back(sk.sets);
    sync.skew_ms_mean.push_back(static_cast<float>(sk.mean_ms));
    sync.skew_ms_max_abs.push_back(static_cast<float>(sk.max_abs_ms));
    skews += fmt::format("{}{} {:+.1f}", skews.empty() ? "" : " ", c.camera_id, sk.mean_ms);
  }
  m.num_cameras = static_cast<int16_t>(m.cameras.size());
  m.queue_names = {"frames", "detections"};
  m.queue_depths = {queued_frames, detections_->size()};
  m.num_queues = 2;
  // The running calibration's (a reload may add objects when the config lists none).
  const auto rig = tracking_->snapshot();
  m.objects_configured =
      static_cast<int16_t>(rig ? rig->calibration.objects.size() : options_->objects.size());
  m.objects_tracked = static_cast<int16_t>(tc.objects_tracking.load());
  publisher_->PublishStatus(m);
  sync.utime = m.utime;
  sync.num_cameras = m.num_cameras;
  sync.frames_replaced = static_cast<int64_t>(tc.frames_replaced.load());
  publisher_->PublishSync(sync);
  if (receiver_) {  // the fusion node's view of each detection node
    mctrack::node_status_t ns;
    ns.utime = m.utime;
    ns.node_id = options_->node_id;
    ns.role = mctrack::node_status_t::FUSE;
    ns.calibration_id = m.calibration_id;
    ns.num_cameras = 0;
    ns.messages_sent = ns.send_failures = 0;
    receiver_->FillPeers(now, LateFrames(), &ns);
    publisher_->PublishNodeStatus(ns);
  }
  const uint64_t sets = tc.sets.load();
  const double rate = (sets - last_sets_) / period_s;
  last_sets_ = sets;
  const std::string health = tracking_->CameraHealthText();  // bumped cameras, if any
  return fmt::format(
      "tracking {}/{} objects; {}/{} cameras streaming; {:.1f} frame sets/s; "
      "solve p50 {:.0f} us; calibration {}; skew ms ({}) {}{}{}{}{}{}",
      m.objects_tracked, m.objects_configured, streaming, m.num_cameras, rate, solve.p50,
      m.calibration_id.substr(0, 8),
      sync.grouping == mctrack::camera_sync_t::NEAREST ? "free-running" : "triggered", skews,
      health.empty() ? "" : "; ", health, nodes_text_.empty() ? "" : "; ", nodes_text_,
      WaitingText(cameras_));
}

}  // namespace mct::daemon
