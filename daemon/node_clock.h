// Each node's clock as PTP sees it (docs/scale-out.md "Clocks", lcmtypes/node_clock_t.lcm).
// ClockMonitor: this host's ptp4l, read over its management socket (daemon/ptp_client.h) by a
// worker thread once per period, never on a hot path; the supervisor publishes node_clock_t at
// 1 Hz from the last reading. PeerClocks: on the fusion node, the detection nodes' reports
// (received on the NodeReceiver's thread), shown in the status line next to the fusion node's
// own one-way estimate, and journaled when a node reports an offset beyond the frame-set
// tolerance.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "core/base/result.h"
#include "daemon/daemon_config.h"
#include "daemon/periodic_worker.h"
#include "daemon/ptp_client.h"
#include "mctrack/node_clock_t.hpp"

namespace mct::daemon {

struct ClockMonitorOptions {
  std::string ptp_socket;  // node.ptp_socket: ptp4l's uds_address; "": nothing read (SOURCE_NONE)
  int64_t period_ns = 1'000'000'000;
  int timeout_ms = 200;  // per management request
  // Test hook (MCTRACKD_TEST_PTP_OFFSET_NS): report this offset instead of reading ptp4l.
  std::optional<int64_t> test_offset_ns;
};

class ClockMonitor {
 public:
  explicit ClockMonitor(const ClockMonitorOptions& options);
  ~ClockMonitor();
  void Start();
  void Stop();  // joins
  // This node's part of m (source .. sync_age_ms) at monotonic now_ns.
  void Fill(int64_t now_ns, mctrack::node_clock_t* m) const;
  // The offset from master of a valid reading (or the test hook's); none without one.
  std::optional<int64_t> ValidOffsetNs(int64_t now_ns) const;

 private:
  void Run();                    // the worker thread's reading, once per period
  void Poll(PtpClient* client);  // one reading, under nothing (takes mu_ to store)
  ClockMonitorOptions options_;
  std::unique_ptr<PtpClient> client_;  // the worker thread's (opened again after a failure)
  mutable std::mutex mu_;
  std::optional<PtpReading> last_;
  int64_t last_ok_ns_ = 0, ingress_changed_ns_ = 0;
  std::string error_;
  bool reported_error_ = false;
  PeriodicWorker worker_;  // last: stopped before the members it uses go
};

// Fusion node: the detection nodes' node_clock_t.
class PeerClocks {
 public:
  // tolerance_ns: the frame-set tolerance; estimate_ms(id): the one-way estimate (NaN: none).
  PeerClocks(std::string own_id, int64_t tolerance_ns,
             std::function<double(const std::string&)> estimate_ms);
  void Handle(const lcm::ReceiveBuffer* rbuf, const std::string& channel);  // LCM thread
  // This node's own PTP offset (a valid reading, or none); set before the LCM thread runs.
  // With it, a peer whose report (peer - own offset) and the one-way estimate disagree by more
  // than the tolerance is journaled: one host's system clock does not follow its PTP clock.
  void SetOwnOffset(std::function<std::optional<int64_t>()> own) { own_offset_ = std::move(own); }
  // Journals offsets crossing the tolerance; returns the status line's part ("" without reports).
  std::string Supervise(int64_t now_ns);
  void FillPeers(int64_t now_ns, mctrack::node_clock_t* m) const;

 private:
  struct Peer {
    mctrack::node_clock_t last;
    int64_t received_ns = 0;  // monotonic
    bool reported_beyond = false;
    bool reported_disagree = false;
  };
  // Report and one-way estimate disagree by more than the tolerance (false if either is missing).
  bool Disagree(const Peer& p, double estimate_ms, double* expected_ms) const;
  bool Beyond(const Peer& p) const;
  std::string own_id_;
  int64_t tolerance_ns_;
  std::function<double(const std::string&)> estimate_ms_;
  std::function<std::optional<int64_t>()> own_offset_;
  mutable std::mutex mu_;
  std::vector<Peer> peers_;
  mctrack::node_clock_t message_;  // decoded into (LCM thread)
};

// The service's part: this host's ClockMonitor and node_clock_t on lcm.node_clock_channel at
// 1 Hz (its own LCM instance: the service's publisher is left as it is).
class NodeClockReporter {
 public:
  // Roles detect and fuse, and role all with a node.ptp_socket; else null (not an error).
  static Result<std::unique_ptr<NodeClockReporter>> Create(const DaemonOptions& options);
  void Start() { monitor_->Start(); }
  void Stop() { monitor_->Stop(); }
  // Supervisor: publishes this node's reading and, on the fusion node, its peers'.
  void Publish(int64_t now_ns, const PeerClocks* peers);
  std::optional<int64_t> OwnOffsetNs(int64_t now_ns) const {
    return monitor_->ValidOffsetNs(now_ns);
  }

 private:
  NodeClockReporter() = default;
  std::unique_ptr<ClockMonitor> monitor_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::string channel_, node_id_;
  int8_t role_ = 0;
};

const char* PortStateName(int port_state);

}  // namespace mct::daemon
