// `role: fuse` (docs/scale-out.md): the LCM subscriber for the detection nodes' detections.
// Its own thread and LCM instance (the service's URL) receive node_detections_t on
// node_detections_channel_prefix + camera id, check them (a camera of fuse.cameras, the
// calibration in use), move their stamps onto this host's monotonic clock and hand them to the
// tracker thread through the same bounded detection queue the local cameras use: a swap, O(1)
// in the number of queued items; when the queue is full the OLDEST item is dropped (counted
// by the queue). The frame-set assembler then groups them with the local cameras' frames by
// trigger time; a detection no set can take any more is counted late per node.
// Per node (by node_id): received, late, refused, lost (frame_seq gaps) and when it was last
// heard; the supervisor's Supervise() logs nodes that joined, went silent (their cameras gone
// after fuse.node_timeout_ms), came back or send another calibration.
// Ownership: borrows the queue; the snapshot function reads the tracker's calibration.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "core/base/result.h"
#include "daemon/bounded_queue.h"
#include "daemon/frame_trace.h"
#include "daemon/node_clock.h"
#include "daemon/pipeline_types.h"
#include "daemon/prediction_routes.h"
#include "mctrack/node_detections_t.hpp"
#include "mctrack/node_status_t.hpp"

namespace mct::daemon {

inline constexpr int kClockWindows = 10;  // NodeReceiverOptions::clock_window_ns each
// LCM's queue of received messages waiting for the receiver thread: this many per camera of
// fuse.cameras, at least kLcmQueueMin (LCM's default is 30 for all of them).
inline constexpr int kLcmQueuePerCamera = 16;
inline constexpr int kLcmQueueMin = 64;

struct NodeReceiverOptions {
  std::string url;
  std::string channel_prefix;        // lcm.node_detections_channel_prefix
  std::vector<std::string> cameras;  // fuse.cameras
  int first_camera = 0;              // daemon camera index of cameras[0]
  int64_t node_timeout_ns = 500'000'000;
  // Clock check (docs/scale-out.md, "Clocks"): the node's clock offset from this one is
  // estimated from what arrives, as NTP's one-way filter does: the smallest (arrival here -
  // detect_done_realtime_ns) over the last kClockWindows clock windows (a few slow seconds of
  // an overloaded node or receiver do not make a clock "behind") is the network's smallest
  // delay minus the offset. Below -clock_limit_ns the node's clock is ahead by more than that
  // (its detections finish after they arrive); above +clock_limit_ns it is behind by about that
  // much (or its messages never arrive faster: indistinguishable one-way). Either way its
  // trigger times cannot be placed in frame sets (the frame-set tolerance; a whole period behind
  // would put every frame into the previous trigger's set): its detections are refused. 0: no
  // check.
  int64_t clock_limit_ns = 0;
  int64_t clock_window_ns = 1'000'000'000;
  // Test hook (MCTRACKD_TEST_RECEIVE_LOSS_PCT): this percentage of the messages is discarded
  // on arrival, before anything is counted, as multicast loss would (seeded: reproducible).
  double test_loss_pct = 0.0;
  // The detection nodes' node_clock_t (lcm.node_clock_channel; "": not subscribed) and this
  // node's id (its own reports are skipped): shown in the status line (daemon/node_clock.h).
  std::string clock_channel;
  std::string node_id;
  // node.rt_priority: SCHED_FIFO priority of the receiver thread and of LCM's receive thread
  // under it (daemon/thread_settings.h); unset: SCHED_OTHER.
  std::optional<int> rt_priority;
  // MCTRACKD_TEST_TRACE: a row per message handed on (borrowed, outlives the receiver), or null.
  FrameTrace* trace = nullptr;
};

class NodeReceiver final : public CameraNodes {
 public:
  using SnapshotFn = std::function<std::shared_ptr<const RigSnapshot>()>;
  static Result<std::unique_ptr<NodeReceiver>> Create(const NodeReceiverOptions& options,
                                                      BoundedQueue<CameraDetections>* out,
                                                      SnapshotFn snapshot);
  ~NodeReceiver() override;
  void Start();
  void Stop();  // joins

  int num_cameras() const { return static_cast<int>(options_.cameras.size()); }
  int first_camera() const { return options_.first_camera; }  // daemon index of cameras[0]
  // Supervisor: remote camera r (fuse.cameras[r]) now.
  struct CameraView {
    bool alive = false;  // heard within the node timeout, calibration matching
    uint64_t received = 0;
    uint64_t lost = 0;
  };
  CameraView camera(int r, int64_t now_ns) const;
  // CameraNodes (lcm.predictions_per_node): the node whose detections of camera r were last
  // used (its index into the nodes, stable; -1: none yet), without a lock; and its id.
  int CameraNodeIndex(int r) const override {
    return camera_node_[r].load(std::memory_order_relaxed);
  }
  std::string NodeId(int node) const override;
  // Supervisor: logs what changed since the last call (joined, gone, back, calibration refused
  // or matching again); `late` = per daemon camera, frames the assembler could not place.
  // Returns the status line's part ("" when every node is fine).
  std::string Supervise(int64_t now_ns, const std::vector<uint64_t>& late);
  // The peers' part of node_status_t (and the per-peer delay window restarts).
  void FillPeers(int64_t now_ns, const std::vector<uint64_t>& late, mctrack::node_status_t* m);
  std::vector<std::string> StopSummary(const std::vector<uint64_t>& late) const;
  int64_t heartbeat_ns() const { return heartbeat_ns_.load(std::memory_order_relaxed); }
  // The one-way estimate of node `id`'s clock offset from this node's over the last clock
  // windows: -(smallest delay), ms (the offset minus the smallest network delay); NaN: unknown.
  double OneWayOffsetMs(const std::string& id) const;
  const PeerClocks* clocks() const { return clocks_.get(); }  // null without clock_channel
  // This node's own PTP offset for the peers' comparison (PeerClocks::SetOwnOffset); before Start.
  void SetOwnClockOffset(std::function<std::optional<int64_t>()> own) {
    if (clocks_) clocks_->SetOwnOffset(std::move(own));
  }

 private:
  struct Node {
    std::string id;
    std::string calibration_id;
    std::vector<int> cameras;  // remote camera indices heard from this node
    int64_t last_ns = 0;       // monotonic, last message
    uint64_t received = 0, refused = 0, lost = 0;
    bool refused_now = false;  // its last message was refused (calibration or clock)
    enum class Clock { kOk, kAhead, kBehind } clock = Clock::kOk;  // the last message's check
    double clock_off_ms = 0.0;    // kAhead: by at least this much; kBehind: by about this much
    int64_t window_start_ns = 0;  // monotonic, the current clock window's start
    std::array<int64_t, kClockWindows> window_min_ns;  // ring: the last windows' smallest delay
    int window = 0;                                    // the current one
    int64_t behind_since_ns = 0;  // monotonic: first message of the current kBehind stretch
    Node() { window_min_ns.fill(INT64_MAX); }
    bool reported_gone = false;  // Supervise() said it went silent
    bool reported_refused = false;
    bool reported_clock = false;
    bool reported_joined = false;
    double delay_min_ms = 1e300;  // this period
    void CheckClock(int64_t delay_ns, int64_t now_ns, const NodeReceiverOptions& o);
  };
  struct Camera {
    int64_t last_ns = 0;
    int64_t last_seq = -1;
    uint64_t received = 0, lost = 0;
    int node = -1;  // index into nodes_
  };
  NodeReceiver() = default;
  void Run();
  void Handle(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  std::string SuperviseNodes(int64_t now_ns, const std::vector<uint64_t>& late);
  Node& FindNode(const std::string& id);  // under mu_
  uint64_t NodeLate(const Node& n, const std::vector<uint64_t>& late) const;
  void ReportClock(Node& n, int64_t now_ns) const;  // under mu_, Supervise()

  NodeReceiverOptions options_;
  BoundedQueue<CameraDetections>* out_ = nullptr;
  SnapshotFn snapshot_;
  std::unique_ptr<lcm::LCM> lcm_;
  mctrack::node_detections_t message_;  // decoded into, reused
  CameraDetections item_;
  mutable std::mutex mu_;  // nodes_, cameras_
  std::vector<Node> nodes_;
  std::vector<Camera> cameras_;
  // cameras_[r].node, for CameraNodeIndex (written with it under mu_, read without).
  std::unique_ptr<std::atomic<int>[]> camera_node_;
  uint64_t malformed_ = 0;
  uint64_t loss_state_ = 0x9e3779b97f4a7c15ULL;  // test_loss_pct's generator (receiver thread)
  std::atomic<bool> quit_{false};
  std::atomic<int64_t> heartbeat_ns_{0};
  std::unique_ptr<PeerClocks> clocks_;  // called on this thread, locks its own mutex
  std::thread thread_;
};

}  // namespace mct::daemon
