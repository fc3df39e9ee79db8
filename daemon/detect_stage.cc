#include "daemon/detect_stage.h"

#include <poll.h>

#include <algorithm>
#include <cctype>
#include <string>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/base/clock.h"
#include "daemon/node_messages.h"
#include "daemon/thread_settings.h"

namespace mct::daemon {
namespace {

constexpr int kPredictionQueue = 64;

// An LCM channel name (a regular expression to LCM) matching exactly s: ASCII punctuation
// escaped (LCM anchors the expression itself).
std::string RegexLiteral(const std::string& s) {
  std::string r;
  for (const char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    if (u < 0x80 && !std::isalnum(u) && ch != '_') r += '\\';
    r += ch;
  }
  return r;
}

}  // namespace

DetectStage::DetectStage(const DetectStageOptions& options, std::shared_ptr<const RigSnapshot> rig,
                         BoundedQueue<CameraDetections>* in, Publisher* publisher,
                         PredictionBoard* predictions)
    : options_(options),
      in_(in),
      publisher_(publisher),
      rig_(std::move(rig)),
      predictions_(predictions) {}

Result<std::unique_ptr<DetectStage>> DetectStage::Create(const DetectStageOptions& options,
                                                         std::shared_ptr<const RigSnapshot> rig,
                                                         BoundedQueue<CameraDetections>* in,
                                                         Publisher* publisher,
                                                         PredictionBoard* predictions) {
  std::unique_ptr<DetectStage> d(
      new DetectStage(options, std::move(rig), in, publisher, predictions));
  if (!options.url.empty()) {
    // Every camera's predictions reach this socket (one URL for all nodes): a larger buffer
    // than the kernel's default, unless the URL sets one.
    auto l = OpenLcm("lcm.predictions_url (default lcm.url)", options.url, "for predictions",
                     kNodeRecvBufBytes);
    if (!l.ok()) return l.error();
    d->lcm_ = std::move(*l);
    // One subscription per own camera (exact channel names): LCM's receive thread drops the
    // other nodes' cameras' predictions before they are queued or decoded. Each with room for
    // a few periods' messages (LCM's default of 30 per subscription drops the newest). The
    // first one starts that thread (node_receiver.cc): named, and real-time with the others.
    const ThreadsStartedHere lcm_thread;
    for (const std::string& id : options.camera_ids)
      d->lcm_
          ->subscribe(options.predictions_prefix + RegexLiteral(id), &DetectStage::OnPredictions,
                      d.get())
          ->setQueueCapacity(kPredictionQueue);
    lcm_thread.Apply("LCM receive thread (lcm.predictions_url)", "mct-pred-lcm",
                     options.rt_priority);
    if (!options.node_status_channel.empty()) {
      // node_status_t comes on the fusion node's main URL: the same socket unless predictions
      // have a URL of their own.
      lcm::LCM* status = d->lcm_.get();
      if (options.status_url != options.url) {
        auto sl = OpenLcm("lcm.url", options.status_url, "for node_status_t");
        if (!sl.ok()) return sl.error();
        d->status_lcm_ = std::move(*sl);
        status = d->status_lcm_.get();
      }
      status->subscribe(options.node_status_channel, &DetectStage::OnNodeStatus, d.get());
    }
  }
  return d;
}

DetectStage::~DetectStage() { Stop(); }

void DetectStage::Start() {
  quit_ = false;
  heartbeat_ns_ = MonotonicNowNs();
  thread_ = std::thread([this] { Run(); });
  if (lcm_) listener_ = std::thread([this] { Listen(); });
}

void DetectStage::Stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
  if (listener_.joinable()) listener_.join();
}

void DetectStage::Listen() {
  ApplyThreadSettings("predictions listener thread", "mct-pred-rx", std::nullopt,
                      options_.rt_priority);
  if (!status_lcm_) {
    while (!quit_.load(std::memory_order_relaxed)) lcm_->handleTimeout(20);
    return;
  }
  pollfd fds[2] = {{lcm_->getFileno(), POLLIN, 0}, {status_lcm_->getFileno(), POLLIN, 0}};
  while (!quit_.load(std::memory_order_relaxed)) {
    if (::poll(fds, 2, 20) <= 0) continue;
    if (fds[0].revents & POLLIN) lcm_->handle();
    if (fds[1].revents & POLLIN) status_lcm_->handle();
  }
}

// Listener thread: a prediction for one of this node's cameras, made with this node's
// calibration, goes onto the board on this host's monotonic clock.
void DetectStage::OnPredictions(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
  int64_t for_t = 0;
  if (!DecodeMarkerPredictions(rbuf->data, static_cast<int>(rbuf->data_size),
                               &prediction_message_) ||
      !FromMarkerPredictions(prediction_message_,
                             RealtimeMinusMonotonicNs() + options_.test_clock_offset_ns, &quads_,
                             &for_t)) {
    predictions_refused_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const auto it = std::find(options_.camera_ids.begin(), options_.camera_ids.end(),
                            prediction_message_.camera_id);
  if (it == options_.camera_ids.end()) return;  // another node's camera: not ours to use
  const std::shared_ptr<const RigSnapshot> rig = snapshot();
  if (prediction_message_.calibration_id != rig->calibration_id) {
    predictions_refused_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  predictions_->Write(static_cast<int>(it - options_.camera_ids.begin()), quads_, for_t,
                      rig->generation);
  predictions_used_.fetch_add(1, std::memory_order_relaxed);
}

namespace {

// Why a fusion node refuses this node, as far as its node_status_t tells.
std::string RefusedWhy(const std::string& own, const std::string& fusion) {
  if (own != fusion)
    return fmt::format("calibration {} is not its {}", own.substr(0, 8), fusion.substr(0, 8));
  return "clock ahead or behind, or a camera not in its fuse.cameras: see its journal";
}

}  // namespace

// Listener thread: the fusion node's calibration id (the other detection nodes' are not ours
// to follow) and its verdict on this node (journaled when it changes: a refused node's own
// journal and status say so, not only the fusion node's).
void DetectStage::OnNodeStatus(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
  if (status_message_.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) !=
          static_cast<int>(rbuf->data_size) ||
      status_message_.role != mctrack::node_status_t::FUSE)
    return;
  const mctrack::node_status_t& m = status_message_;
  FusionView v;
  v.fusion_id = m.node_id;
  v.fusion_calibration_id = m.calibration_id;
  for (int i = 0; i < m.num_peers; ++i) {
    if (m.peer_ids[i] != options_.node_id) continue;
    v.heard = true;
    v.state = m.peer_state[i];
    v.received = m.peer_received[i];
    v.late = m.peer_late[i];
    v.refused = m.peer_refused[i];
    v.lost = m.peer_lost[i];
  }
  const std::string own = snapshot()->calibration_id;
  std::lock_guard<std::mutex> lock(fusion_mu_);
  const bool was_refused =
      fusion_view_.heard && fusion_view_.state == mctrack::node_status_t::PEER_REFUSED;
  const bool refused = v.heard && v.state == mctrack::node_status_t::PEER_REFUSED;
  if (refused && !was_refused)
    spdlog::error("the fusion node {} refuses this node's detections ({}; docs/scale-out.md)",
                  v.fusion_id, RefusedWhy(own, v.fusion_calibration_id));
  else if (was_refused && v.heard && !refused)
    spdlog::info("the fusion node {} accepts this node's detections again", v.fusion_id);
  fusion_id_ = m.node_id;
  fusion_calibration_id_ = m.calibration_id;
  fusion_heard_ns_ = MonotonicNowNs();
  v.heard_ns = fusion_heard_ns_;
  fusion_view_ = std::move(v);
}

DetectStage::FusionView DetectStage::fusion_view(int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(fusion_mu_);
  if (fusion_heard_ns_ == 0 || now_ns - fusion_heard_ns_ > 3'000'000'000) return FusionView();
  return fusion_view_;
}

std::string DetectStage::FusionText(int64_t now_ns) const {
  if (!lcm_) return "";  // not listening to a fusion node (no predictions URL)
  const FusionView v = fusion_view(now_ns);
  if (v.fusion_id.empty()) return "; no fusion node heard";
  if (!v.heard) return fmt::format("; fusion node {}: has not heard this node", v.fusion_id);
  const std::string own = snapshot()->calibration_id;
  return fmt::format("; fusion node {}: {} ({} received, {} late, {} refused, {} lost)",
                     v.fusion_id,
                     v.state == mctrack::node_status_t::PEER_REFUSED
                         ? "REFUSED (" + RefusedWhy(own, v.fusion_calibration_id) + ")"
                     : v.state == mctrack::node_status_t::PEER_GONE ? std::string("says GONE")
                                                                    : std::string("accepted"),
                     v.received, v.late, v.refused, v.lost);
}

bool DetectStage::FollowCalibration(int64_t now_ns, int64_t follow_ns, std::string* why) {
  std::string fusion_id, fusion_cal;
  {
    std::lock_guard<std::mutex> lock(fusion_mu_);
    if (follow_ns <= 0 || fusion_heard_ns_ == 0 || now_ns - fusion_heard_ns_ > 3'000'000'000) {
      differ_since_ns_ = 0;  // no fusion node heard lately: nothing to follow
      return false;
    }
    fusion_id = fusion_id_;
    fusion_cal = fusion_calibration_id_;
  }
  const std::string own = snapshot()->calibration_id;
  if (fusion_cal == own) {
    if (followed_)
      spdlog::info("calibration {}: the fusion node {}'s again", own.substr(0, 8), fusion_id);
    followed_ = false;
    differ_since_ns_ = 0;
    return false;
  }
  if (differ_since_ns_ == 0) differ_since_ns_ = now_ns;
  if (now_ns - differ_since_ns_ < follow_ns) return false;
  if (follow_reload_ns_ != 0 && now_ns - follow_reload_ns_ < 10 * follow_ns) return false;
  follow_reload_ns_ = now_ns;
  followed_ = true;
  *why = fmt::format(
      "the fusion node {} uses calibration {}, this node {} for {:.1f} s "
      "(node.follow_calibration_s)",
      fusion_id, fusion_cal.substr(0, 8), own.substr(0, 8), (now_ns - differ_since_ns_) * 1e-9);
  return true;
}

void DetectStage::Replace(std::shared_ptr<const RigSnapshot> rig) {
  std::lock_guard<std::mutex> lock(rig_mu_);
  rig_ = std::move(rig);
  rig_version_.fetch_add(1, std::memory_order_release);
}

std::shared_ptr<const RigSnapshot> DetectStage::snapshot() const {
  std::lock_guard<std::mutex> lock(rig_mu_);
  return rig_;
}

void DetectStage::Run() {
  ApplyThreadSettings("node sender thread", "mct-node-tx", std::nullopt, options_.rt_priority);
  CameraDetections item;
  while (!quit_.load(std::memory_order_relaxed)) {
    const bool got = in_->PopFor(&item, 5'000'000);
    heartbeat_ns_.store(MonotonicNowNs(), std::memory_order_relaxed);
    if (!got) continue;
    const int64_t popped = options_.trace ? MonotonicNowNs() : 0;
    const std::shared_ptr<const RigSnapshot> rig = snapshot();
    NodeStamp stamp;
    stamp.node_id = &options_.node_id;
    stamp.calibration_id = &rig->calibration_id;
    stamp.camera_id = &rig->camera(item.camera).id;
    // Read per message: an NTP/PTP step of CLOCK_REALTIME shows in the next message.
    stamp.realtime_minus_mono_ns = RealtimeMinusMonotonicNs() + options_.test_clock_offset_ns;
    ToNodeDetections(item, stamp, &message_);
    if (publisher_->PublishNodeDetections(message_))
      sent_.fetch_add(1, std::memory_order_relaxed);
    else
      failures_.fetch_add(1, std::memory_order_relaxed);
    const int64_t sent = MonotonicNowNs();
    last_sent_ns_.store(sent, std::memory_order_relaxed);
    if (options_.trace)
      options_.trace->Add(item.camera, static_cast<int64_t>(item.sequence),
                          {item.trigger_ns, item.arrival_ns, item.frame_popped_ns,
                           item.detect_start_ns, item.detect_done_ns, popped, sent});
    if (recorder_) recorder_->OnFrame(item);  // one atomic load unless a snapshot waits
    in_->GiveBack(&item);                     // storage back to the detection threads
  }
}

}  // namespace mct::daemon
