#include "daemon/node_clock.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/base/clock.h"
#include "daemon/publisher.h"
#include "mctrack/node_status_t.hpp"

namespace mct::daemon {

const char* PortStateName(int s) {
  static const char* kNames[] = {"UNKNOWN",      "INITIALIZING", "FAULTY", "DISABLED",
                                 "LISTENING",    "PRE_MASTER",   "MASTER", "PASSIVE",
                                 "UNCALIBRATED", "SLAVE"};
  return s >= 0 && s <= 9 ? kNames[s] : "UNKNOWN";
}

namespace {
constexpr int64_t kValidFor = 3'000'000'000;  // a reading older than 3 s is not valid

std::string FormatOffset(int64_t ns) {
  const double a = std::abs(static_cast<double>(ns));
  return a < 1e3   ? fmt::format("{:+d} ns", ns)
         : a < 1e6 ? fmt::format("{:+.1f} us", ns * 1e-3)
                   : fmt::format("{:+.2f} ms", ns * 1e-6);
}

bool DecodeNodeClock(const void* data, int size, mctrack::node_clock_t* m) {
  return m->decode(data, 0, size) == size;
}
}  // namespace

ClockMonitor::ClockMonitor(const ClockMonitorOptions& options) : options_(options) {}
ClockMonitor::~ClockMonitor() { Stop(); }

void ClockMonitor::Start() {
  if (options_.ptp_socket.empty() || options_.test_offset_ns) return;  // nothing to read
  worker_.Start("mct-ptp", options_.period_ns, [this] { Run(); });
}

void ClockMonitor::Stop() {
  worker_.Stop();
  client_.reset();  // a new Start opens the socket again
}

void ClockMonitor::Run() {
  if (!client_) {  // opened (again) here: a failed open is reported like a failed reading
    auto c = PtpClient::Open(options_.ptp_socket);
    if (c.ok()) {
      client_ = std::move(*c);
    } else {
      std::lock_guard<std::mutex> guard(mu_);
      error_ = c.error().message;
      if (!reported_error_)
        spdlog::warn("node.ptp_socket: {}: this node's PTP offset is not reported", error_);
      reported_error_ = true;
    }
  }
  if (client_) Poll(client_.get());
}

void ClockMonitor::Poll(PtpClient* client) {
  auto r = client->Read(options_.timeout_ms);
  const int64_t now = MonotonicNowNs();
  std::lock_guard<std::mutex> lock(mu_);
  if (!r.ok()) {
    error_ = r.error().message;
    if (!reported_error_)
      spdlog::warn("node.ptp_socket: {}: this node's PTP offset is not reported", error_);
    reported_error_ = true;
    return;
  }
  if (reported_error_) spdlog::info("node.ptp_socket {}: ptp4l answers", options_.ptp_socket);
  reported_error_ = false;
  error_.clear();
  if (!last_ || last_->ingress_time_ns != r->ingress_time_ns) ingress_changed_ns_ = now;
  last_ = *r;
  last_ok_ns_ = now;
}

void ClockMonitor::Fill(int64_t now_ns, mctrack::node_clock_t* m) const {
  if (options_.test_offset_ns) {
    m->source = mctrack::node_clock_t::SOURCE_TEST_HOOK;
    m->valid = true;
    m->offset_from_master_ns = *options_.test_offset_ns;
    m->port_state = 9;  // SLAVE
    m->gm_present = true;
    return;
  }
  if (options_.ptp_socket.empty()) {
    m->source = mctrack::node_clock_t::SOURCE_NONE;
    m->error = "no node.ptp_socket";
    return;
  }
  std::lock_guard<std::mutex> lock(mu_);
  m->source = mctrack::node_clock_t::SOURCE_PTP4L;
  m->valid = last_ && now_ns - last_ok_ns_ <= kValidFor;
  m->error = m->valid ? error_ : (error_.empty() ? "no reading yet" : error_);
  if (!last_) return;
  m->offset_from_master_ns = last_->master_offset_ns;
  m->mean_path_delay_ns = last_->mean_path_delay_ns;
  m->port_state = static_cast<int8_t>(last_->port_state);
  m->gm_present = last_->gm_present;
  m->gm_identity = last_->gm_identity;
  m->reading_age_ms = static_cast<float>((now_ns - last_ok_ns_) * 1e-6);
  m->sync_age_ms = static_cast<float>((now_ns - ingress_changed_ns_) * 1e-6);
}

std::optional<int64_t> ClockMonitor::ValidOffsetNs(int64_t now_ns) const {
  if (options_.test_offset_ns) return options_.test_offset_ns;
  std::lock_guard<std::mutex> lock(mu_);
  if (!last_ || now_ns - last_ok_ns_ > kValidFor) return std::nullopt;
  return last_->master_offset_ns;
}

PeerClocks::PeerClocks(std::string own_id, int64_t tolerance_ns,
                       std::function<double(const std::string&)> estimate_ms)
    : own_id_(std::move(own_id)),
      tolerance_ns_(tolerance_ns),
      estimate_ms_(std::move(estimate_ms)) {}

void PeerClocks::Handle(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
  if (!DecodeNodeClock(rbuf->data, static_cast<int>(rbuf->data_size), &message_)) return;
  if (message_.node_id == own_id_) return;  // this node's own message, looped back
  std::lock_guard<std::mutex> lock(mu_);
  auto it = std::find_if(peers_.begin(), peers_.end(),
                         [&](const Peer& p) { return p.last.node_id == message_.node_id; });
  if (it == peers_.end()) it = peers_.insert(peers_.end(), Peer{});
  it->last = message_;
  it->received_ns = MonotonicNowNs();
}

bool PeerClocks::Beyond(const Peer& p) const {
  return p.last.valid && std::abs(p.last.offset_from_master_ns) > tolerance_ns_;
}

bool PeerClocks::Disagree(const Peer& p, double estimate_ms, double* expected_ms) const {
  const std::optional<int64_t> own = own_offset_ ? own_offset_() : std::nullopt;
  if (!own || !p.last.valid || std::isnan(estimate_ms)) return false;
  // Both offsets are from the same master when both hosts follow one grandmaster: the node's
  // clock minus this one's is their difference; the estimate is that minus the network delay.
  *expected_ms = (p.last.offset_from_master_ns - *own) * 1e-6;
  return std::abs(estimate_ms - *expected_ms) > tolerance_ns_ * 1e-6;
}

std::string PeerClocks::Supervise(int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mu_);
  std::string text;
  for (Peer& p : peers_) {
    const mctrack::node_clock_t& c = p.last;
    if (c.source == mctrack::node_clock_t::SOURCE_NONE) continue;  // no PTP there: nothing to show
    const bool beyond = Beyond(p);
    if (beyond && !p.reported_beyond)
      spdlog::error(
          "node {}: reports a PTP offset of {} from its master ({}), beyond the frame-set "
          "tolerance of {:.1f} ms: its trigger times cannot be placed once the clock is that far "
          "off (check ptp4l / phc2sys on that host, docs/scale-out.md)",
          c.node_id, FormatOffset(c.offset_from_master_ns), PortStateName(c.port_state),
          tolerance_ns_ * 1e-6);
    else if (!beyond && p.reported_beyond)
      spdlog::info("node {}: its PTP offset is within the tolerance again ({})", c.node_id,
                   FormatOffset(c.offset_from_master_ns));
    p.reported_beyond = beyond;
    const double est = estimate_ms_(c.node_id);
    double expected_ms = 0.0;
    const bool disagree = Disagree(p, est, &expected_ms);
    if (disagree && !p.reported_disagree)
      spdlog::warn(
          "node {}: PTP puts its clock {:+.2f} ms from this node's, this node measures {:+.2f} ms "
          "(one-way, minus the network delay): off by more than the tolerance of {:.1f} ms, so "
          "a system clock does not follow its PTP clock (phc2sys) on one of the hosts, or the "
          "path is that slow (docs/scale-out.md)",
          c.node_id, expected_ms, est, tolerance_ns_ * 1e-6);
    else if (!disagree && p.reported_disagree)
      spdlog::info("node {}: its PTP report and this node's measurement agree again", c.node_id);
    p.reported_disagree = disagree;
    const std::string one_way = std::isnan(est) ? "" : fmt::format(", one-way {:+.2f} ms", est);
    std::string state;
    if (now_ns - p.received_ns > kValidFor)
      state = "no report for " + fmt::format("{:.0f} s", (now_ns - p.received_ns) * 1e-9);
    else if (!c.valid)
      state = "n/a (" + c.error + ")";
    else
      state =
          fmt::format("{} {}{}{}", c.source == mctrack::node_clock_t::SOURCE_PTP4L ? "ptp" : "test",
                      FormatOffset(c.offset_from_master_ns), c.port_state == 9 ? "" : " ",
                      c.port_state == 9 ? "" : PortStateName(c.port_state));
    text += fmt::format("{}clock {}: {}{}{}{}", text.empty() ? "" : "; ", c.node_id, state,
                        beyond ? " BEYOND TOLERANCE" : "", one_way, disagree ? " DISAGREE" : "");
  }
  return text;
}

void PeerClocks::FillPeers(int64_t now_ns, mctrack::node_clock_t* m) const {
  std::lock_guard<std::mutex> lock(mu_);
  m->num_peers = static_cast<int16_t>(std::min<size_t>(peers_.size(), 32767));
  for (int i = 0; i < m->num_peers; ++i) {
    const Peer& p = peers_[i];
    m->peer_ids.push_back(p.last.node_id);
    m->peer_valid.push_back(p.last.valid && now_ns - p.received_ns <= kValidFor);
    m->peer_offset_from_master_ns.push_back(p.last.offset_from_master_ns);
    m->peer_port_state.push_back(p.last.port_state);
    m->peer_report_age_ms.push_back(static_cast<float>((now_ns - p.received_ns) * 1e-6));
    m->peer_beyond_tolerance.push_back(Beyond(p));
    m->peer_estimate_ms.push_back(static_cast<float>(estimate_ms_(p.last.node_id)));
  }
}

Result<std::unique_ptr<NodeClockReporter>> NodeClockReporter::Create(const DaemonOptions& o) {
  if (o.role == Role::kAll && o.ptp_socket.empty()) return std::unique_ptr<NodeClockReporter>();
  std::unique_ptr<NodeClockReporter> r(new NodeClockReporter());
  ClockMonitorOptions mo;
  mo.ptp_socket = o.ptp_socket;
  if (const char* v = std::getenv("MCTRACKD_TEST_PTP_OFFSET_NS")) {
    mo.test_offset_ns = std::atoll(v);
    spdlog::warn("MCTRACKD_TEST_PTP_OFFSET_NS: reporting a PTP offset of {} ns (test hook)",
                 *mo.test_offset_ns);
  } else if (!o.ptp_socket.empty()) {
    spdlog::info("node.ptp_socket {}: this node's PTP offset is read at 1 Hz", o.ptp_socket);
  }
  r->monitor_ = std::make_unique<ClockMonitor>(mo);
  auto l = OpenLcm("lcm.node_detections_url", o.lcm.NodeDetectionsUrl(),  // node -> fusion
                   "for node_clock_t");
  if (!l.ok()) return l.error();
  r->lcm_ = std::move(*l);
  r->channel_ = o.lcm.node_clock_channel;
  r->node_id_ = o.node_id;
  r->role_ = o.role == Role::kDetect ? mctrack::node_status_t::DETECT
             : o.role == Role::kFuse ? mctrack::node_status_t::FUSE
                                     : mctrack::node_status_t::ALL;
  return r;
}

void NodeClockReporter::Publish(int64_t now_ns, const PeerClocks* peers) {
  mctrack::node_clock_t m{};
  m.utime = MonotonicToUnixUs(now_ns);
  m.node_id = node_id_;
  m.role = role_;
  monitor_->Fill(now_ns, &m);
  if (peers) peers->FillPeers(now_ns, &m);
  (void)lcm_->publish(channel_, &m);  // a lost 1 Hz report is replaced by the next
}

}  // namespace mct::daemon
