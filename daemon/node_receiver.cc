#include "daemon/node_receiver.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "config/lcm_config.h"
#include "core/base/clock.h"
#include "daemon/node_messages.h"
#include "daemon/publisher.h"  // OpenLcm
#include "daemon/thread_settings.h"

namespace mct::daemon {

Result<std::unique_ptr<NodeReceiver>> NodeReceiver::Create(const NodeReceiverOptions& options,
                                                           BoundedQueue<CameraDetections>* out,
                                                           SnapshotFn snapshot) {
  std::unique_ptr<NodeReceiver> r(new NodeReceiver());
  r->options_ = options;
  r->out_ = out;
  r->snapshot_ = std::move(snapshot);
  r->cameras_.resize(options.cameras.size());
  r->camera_node_ = std::make_unique<std::atomic<int>[]>(options.cameras.size());
  for (size_t k = 0; k < options.cameras.size(); ++k) r->camera_node_[k].store(-1);
  // A receive buffer for bursts of every camera's detections of a trigger (unless the URL sets
  // one): the kernel's default drops them while this thread waits for a core.
  auto l = OpenLcm("lcm.node_detections_url (default lcm.url)", options.url,
                   "to receive detections", kNodeRecvBufBytes);
  if (!l.ok()) return l.error();
  r->lcm_ = std::move(*l);
  // Channel names are regular expressions to LCM (the prefix's characters are checked there);
  // the handler takes the camera from the message. The first subscribe starts LCM's receive
  // thread (LCM 1.3-1.5), which reads every datagram before this one's handle() does: the same
  // name scheme and priority. (An LCM starting it in handle() instead would start it from the
  // receiver thread, whose priority it then inherits.)
  const ThreadsStartedHere lcm_thread;
  lcm::Subscription* sub =
      r->lcm_->subscribe(options.channel_prefix + ".*", &NodeReceiver::Handle, r.get());
  lcm_thread.Apply("LCM receive thread (lcm.node_detections_url)", "mct-node-lcm",
                   options.rt_priority);
  // LCM keeps at most 30 received messages per subscription waiting for handle() and drops
  // the NEWEST beyond that (lcm_try_enqueue_message): all cameras' detections of one trigger
  // arrive within a millisecond, so at 32+ cameras one late wake-up of this thread lost
  // datagrams before anything saw them (docs/benchmarks.md). Room for kLcmQueuePerCamera
  // frames of every camera; the detection queue behind it drops the oldest.
  sub->setQueueCapacity(
      std::max(kLcmQueueMin, kLcmQueuePerCamera * static_cast<int>(options.cameras.size())));
  if (!options.clock_channel.empty()) {
    NodeReceiver* self = r.get();
    r->clocks_ = std::make_unique<PeerClocks>(
        options.node_id, options.clock_limit_ns,
        [self](const std::string& id) { return self->OneWayOffsetMs(id); });
    r->lcm_->subscribe(options.clock_channel, &PeerClocks::Handle, r->clocks_.get());
  }
  return r;
}

NodeReceiver::~NodeReceiver() { Stop(); }

void NodeReceiver::Start() {
  quit_ = false;
  heartbeat_ns_ = MonotonicNowNs();
  thread_ = std::thread([this] { Run(); });
}

void NodeReceiver::Stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
}

void NodeReceiver::Run() {
  ApplyThreadSettings("node receiver thread", "mct-node-rx", std::nullopt, options_.rt_priority);
  while (!quit_.load(std::memory_order_relaxed)) {
    lcm_->handleTimeout(20);  // the callback runs here, on this thread
    heartbeat_ns_.store(MonotonicNowNs(), std::memory_order_relaxed);
  }
}

void NodeReceiver::Node::CheckClock(int64_t delay_ns, int64_t now_ns,
                                    const NodeReceiverOptions& o) {
  if (now_ns - window_start_ns >= o.clock_window_ns) {
    window = (window + 1) % kClockWindows;
    window_min_ns[window] = INT64_MAX;
    window_start_ns = now_ns;
  }
  window_min_ns[window] = std::min(window_min_ns[window], delay_ns);
  // The smallest delay seen lately: one message that came fast proves the clock is not behind
  // (a slow one is only a slow one); one that "came before it was sent" proves it is ahead.
  const int64_t est = *std::min_element(window_min_ns.begin(), window_min_ns.end());
  const Clock before = clock;
  clock = o.clock_limit_ns <= 0     ? Clock::kOk
          : est < -o.clock_limit_ns ? Clock::kAhead
          : est > o.clock_limit_ns  ? Clock::kBehind
                                    : Clock::kOk;
  clock_off_ms = std::abs(static_cast<double>(est)) * 1e-6;
  if (clock == Clock::kBehind && before != Clock::kBehind) behind_since_ns = now_ns;
}

NodeReceiver::Node& NodeReceiver::FindNode(const std::string& id) {
  for (Node& n : nodes_)
    if (n.id == id) return n;
  nodes_.emplace_back();
  nodes_.back().id = id;
  return nodes_.back();
}

void NodeReceiver::Handle(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
  if (options_.test_loss_pct > 0.0) {  // xorshift64: cheap, seeded, no allocation
    loss_state_ ^= loss_state_ << 13;
    loss_state_ ^= loss_state_ >> 7;
    loss_state_ ^= loss_state_ << 17;
    if ((loss_state_ % 10000) < options_.test_loss_pct * 100.0) return;
  }
  const int64_t now = MonotonicNowNs();
  const int64_t rt_minus_mono = RealtimeMinusMonotonicNs();
  if (!DecodeNodeDetections(rbuf->data, static_cast<int>(rbuf->data_size), &message_)) {
    std::lock_guard<std::mutex> lock(mu_);
    ++malformed_;
    return;
  }
  const auto cam_it =
      std::find(options_.cameras.begin(), options_.cameras.end(), message_.camera_id);
  const int r =
      cam_it == options_.cameras.end() ? -1 : static_cast<int>(cam_it - options_.cameras.begin());
  const std::shared_ptr<const RigSnapshot> rig = snapshot_();
  std::lock_guard<std::mutex> lock(mu_);
  Node& node = FindNode(message_.node_id);
  node.last_ns = now;
  ++node.received;
  node.calibration_id = message_.calibration_id;
  const int64_t delay_ns = now + rt_minus_mono - message_.detect_done_realtime_ns;
  node.delay_min_ms = std::min(node.delay_min_ms, delay_ns * 1e-6);
  node.CheckClock(delay_ns, now, options_);
  // Another calibration's corners would be solved with the wrong camera poses; a clock off by
  // more than the tolerance would put them into another trigger's set: both refused.
  node.refused_now =
      message_.calibration_id != rig->calibration_id || node.clock != Node::Clock::kOk;
  // Its cameras are listed even while refused (the journal says which ones are not used).
  if (r >= 0 && std::find(node.cameras.begin(), node.cameras.end(), r) == node.cameras.end())
    node.cameras.push_back(r);
  const int node_index = static_cast<int>(&node - nodes_.data());
  if (r < 0 || node.refused_now) {
    ++node.refused;
    // Its sequence is followed while refused: refused frames are not counted lost later.
    if (r >= 0 && cameras_[r].node == node_index) cameras_[r].last_seq = message_.frame_seq;
    return;
  }
  Camera& cam = cameras_[r];
  if (cam.node != node_index) cam.last_seq = -1;  // moved to another node: a new sequence
  cam.node = node_index;
  camera_node_[r].store(node_index, std::memory_order_relaxed);
  // A restarted node counts from 0 again: a smaller sequence starts over, no loss counted.
  if (cam.last_seq >= 0 && message_.frame_seq > cam.last_seq + 1) {
    const uint64_t gap = static_cast<uint64_t>(message_.frame_seq - cam.last_seq - 1);
    cam.lost += gap;
    node.lost += gap;
  }
  cam.last_seq = message_.frame_seq;
  cam.last_ns = now;
  ++cam.received;
  if (!item_.has_storage()) out_->TakeSpare(&item_);
  if (!FromNodeDetections(message_, options_.first_camera + r, rt_minus_mono, now, &item_)) {
    ++malformed_;
    return;
  }
  // The node's calibration is this one (the id checked above): its frame set may switch.
  item_.rig_generation = rig->generation;
  const int64_t trigger = item_.trigger_ns;
  out_->Push(std::move(item_));  // a swap; item_ holds an empty shell or the dropped oldest
  if (options_.trace)  // LCM's receive thread's stamp (CLOCK_REALTIME us), handled, pushed
    options_.trace->Add(options_.first_camera + r, message_.frame_seq,
                        {trigger, message_.detect_done_realtime_ns - rt_minus_mono,
                         rbuf->recv_utime * 1000 - rt_minus_mono, now, MonotonicNowNs()});
}

NodeReceiver::CameraView NodeReceiver::camera(int r, int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mu_);
  const Camera& c = cameras_[r];
  CameraView v;
  v.received = c.received;
  v.lost = c.lost;
  v.alive = c.last_ns > 0 && now_ns - c.last_ns <= options_.node_timeout_ns && c.node >= 0 &&
            !nodes_[c.node].refused_now;
  return v;
}

std::string NodeReceiver::NodeId(int node) const {
  std::lock_guard<std::mutex> lock(mu_);
  return node >= 0 && node < static_cast<int>(nodes_.size()) ? nodes_[node].id : std::string();
}

uint64_t NodeReceiver::NodeLate(const Node& n, const std::vector<uint64_t>& late) const {
  uint64_t sum = 0;
  const int index = static_cast<int>(&n - nodes_.data());
  for (int r : n.cameras) {
    // A camera it sends but is refused for (another node's, in use) is not its late.
    if (cameras_[r].node != index) continue;
    const size_t k = static_cast<size_t>(options_.first_camera + r);
    if (k < late.size()) sum += late[k];
  }
  return sum;
}

namespace {

std::string CameraList(const std::vector<std::string>& ids, const std::vector<int>& cams) {
  std::string s;
  for (int r : cams) s += (s.empty() ? "" : ", ") + ids[r];
  return s.empty() ? "none yet" : s;
}

}  // namespace

void NodeReceiver::ReportClock(Node& n, int64_t now_ns) const {
  const double tol_ms = options_.clock_limit_ns * 1e-6;
  // A clock ahead is proven by one message; "behind" is journaled once it lasted a window (a
  // node's first detections after its start are often slow: refused, counted, not reported).
  const bool report =
      n.clock == Node::Clock::kAhead ||
      (n.clock == Node::Clock::kBehind && now_ns - n.behind_since_ns >= options_.clock_window_ns);
  if (report && !n.reported_clock) {
    n.reported_clock = true;
    if (n.clock == Node::Clock::kAhead)
      spdlog::error(
          "node {}: its clock is at least {:.1f} ms ahead of this node's (its detections finish "
          "after they arrive here; tolerance {:.1f} ms): they cannot be placed in frame sets and "
          "are refused (check PTP on both hosts, docs/scale-out.md)",
          n.id, n.clock_off_ms, tol_ms);
    else
      spdlog::error(
          "node {}: its clock is about {:.1f} ms behind this node's, or none of its messages "
          "arrives faster (the smallest delay over the last {:.0f} s; tolerance {:.1f} ms): "
          "its trigger times cannot be placed in frame sets and its detections are refused "
          "(check PTP on both hosts, docs/scale-out.md)",
          n.id, n.clock_off_ms, kClockWindows * options_.clock_window_ns * 1e-9, tol_ms);
  } else if (n.clock == Node::Clock::kOk && n.reported_clock) {
    n.reported_clock = false;
    spdlog::info("node {}: its clock agrees again (within {:.1f} ms)", n.id, tol_ms);
  }
}

double NodeReceiver::OneWayOffsetMs(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mu_);
  for (const Node& n : nodes_) {
    if (n.id != id) continue;
    const int64_t est = *std::min_element(n.window_min_ns.begin(), n.window_min_ns.end());
    return est == INT64_MAX ? NAN : -est * 1e-6;
  }
  return NAN;
}

std::string NodeReceiver::Supervise(int64_t now_ns, const std::vector<uint64_t>& late) {
  std::string text = SuperviseNodes(now_ns, late);
  // The clock reports after the nodes' lock is released (the estimate takes it again).
  const std::string clocks = clocks_ ? clocks_->Supervise(now_ns) : std::string();
  return text.empty() || clocks.empty() ? text + clocks : text + "; " + clocks;
}

std::string NodeReceiver::SuperviseNodes(int64_t now_ns, const std::vector<uint64_t>& late) {
  const std::string own = snapshot_()->calibration_id;
  std::lock_guard<std::mutex> lock(mu_);
  std::string text;
  for (Node& n : nodes_) {
    const std::string cams = CameraList(options_.cameras, n.cameras);
    const bool silent = now_ns - n.last_ns > options_.node_timeout_ns;
    if (!n.reported_joined && !n.cameras.empty()) {
      n.reported_joined = true;
      spdlog::info("node {}: joined (calibration {})", n.id, n.calibration_id.substr(0, 8));
    }
    if (silent && !n.reported_gone) {
      n.reported_gone = true;
      spdlog::warn("node {}: not heard for {:.0f} ms: cameras {} gone, tracking from the rest",
                   n.id, (now_ns - n.last_ns) * 1e-6, cams);
    } else if (!silent && n.reported_gone) {
      n.reported_gone = false;
      spdlog::info("node {}: back, cameras {}", n.id, cams);
    }
    ReportClock(n, now_ns);
    const bool calibration_refused = n.refused_now && n.clock == Node::Clock::kOk;
    if (calibration_refused && !n.reported_refused) {
      n.reported_refused = true;
      spdlog::error(
          "node {}: calibration {} is not this node's {}: its detections are refused (install "
          "the same calibration file on every node, docs/scale-out.md)",
          n.id, n.calibration_id.substr(0, 8), own.substr(0, 8));
    } else if (!calibration_refused && n.reported_refused) {
      n.reported_refused = false;
      spdlog::info("node {}: calibration {} matches again", n.id, own.substr(0, 8));
    }
    if (silent || n.refused_now || n.lost > 0 || NodeLate(n, late) > 0)
      text += fmt::format(
          "{}node {} {}: {} received, {} late, {} refused, {} lost", text.empty() ? "" : "; ", n.id,
          silent                            ? "GONE"
          : n.clock == Node::Clock::kAhead  ? std::string("REFUSED (clock ahead)")
          : n.clock == Node::Clock::kBehind ? std::string("REFUSED (clock behind)")
          : n.refused_now ? "REFUSED (calibration " + n.calibration_id.substr(0, 8) + ")"
                          : "ok",
          n.received, NodeLate(n, late), n.refused, n.lost);
  }
  return text;
}

void NodeReceiver::FillPeers(int64_t now_ns, const std::vector<uint64_t>& late,
                             mctrack::node_status_t* m) {
  std::lock_guard<std::mutex> lock(mu_);
  m->num_peers = static_cast<int16_t>(std::min<size_t>(nodes_.size(), 32767));
  for (int i = 0; i < m->num_peers; ++i) {
    Node& n = nodes_[i];
    const bool silent = now_ns - n.last_ns > options_.node_timeout_ns;
    std::string cams;
    for (int r : n.cameras) cams += (cams.empty() ? "" : ",") + options_.cameras[r];
    m->peer_ids.push_back(n.id);
    m->peer_state.push_back(silent          ? mctrack::node_status_t::PEER_GONE
                            : n.refused_now ? mctrack::node_status_t::PEER_REFUSED
                                            : mctrack::node_status_t::PEER_OK);
    m->peer_calibration_ids.push_back(n.calibration_id);
    m->peer_cameras.push_back(cams);
    m->peer_received.push_back(static_cast<int64_t>(n.received));
    m->peer_late.push_back(static_cast<int64_t>(NodeLate(n, late)));
    m->peer_refused.push_back(static_cast<int64_t>(n.refused));
    m->peer_lost.push_back(static_cast<int64_t>(n.lost));
    m->peer_silent_ms.push_back(static_cast<float>((now_ns - n.last_ns) * 1e-6));
    m->peer_delay_ms_min.push_back(n.delay_min_ms < 1e299 ? static_cast<float>(n.delay_min_ms)
                                                          : 0.0f);
    n.delay_min_ms = 1e300;
  }
}

std::vector<std::string> NodeReceiver::StopSummary(const std::vector<uint64_t>& late) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> lines;
  for (const Node& n : nodes_)
    lines.push_back(fmt::format(
        "node {}: {} detections received, {} late, {} refused, {} lost; cameras {}", n.id,
        n.received, NodeLate(n, late), n.refused, n.lost, CameraList(options_.cameras, n.cameras)));
  if (malformed_ > 0) lines.push_back(fmt::format("{} malformed node messages", malformed_));
  return lines;
}

}  // namespace mct::daemon
