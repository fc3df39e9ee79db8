// lcm.predictions_per_node (role fuse, docs/scale-out.md "URLs"): each received camera's
// predictions go to the URL of the detection node that sends it. Which node that is changes
// rarely (a node's first message, a camera moved to another node), the predictions go out per
// camera and frame set: PredictionRoutes resolves a camera's node to a Publisher route once,
// when the node changes, so that the per-set path is one relaxed atomic load and a compare (no
// lock, no string, no look-up by name).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace mct::daemon {

// Who sends each received camera (NodeReceiver). Node indices are stable: a node keeps its
// index for the whole run (also while gone, and when it comes back).
class CameraNodes {
 public:
  virtual ~CameraNodes() = default;
  // Any thread, no lock: the node whose detections of received camera r were last used; -1
  // when none yet.
  virtual int CameraNodeIndex(int r) const = 0;
  // The id of node `node` (an index CameraNodeIndex returned); may lock.
  virtual std::string NodeId(int node) const = 0;
};

// One thread's (the tracker's) cache of camera -> route. `resolve` turns a node id into a
// route (Publisher::PredictionsRoute: opens the node's URL at its first use).
class PredictionRoutes {
 public:
  static constexpr int kNoRoute = -1;  // no node sends the camera yet: nobody to tell
  using Resolve = std::function<int(const std::string& node_id)>;
  PredictionRoutes(int cameras, const CameraNodes* nodes, Resolve resolve)
      : nodes_(nodes), resolve_(std::move(resolve)), cache_(cameras) {}

  // Received camera r's route now (kNoRoute: none); resolves only when its node changed.
  int Route(int r) {
    Entry& e = cache_[r];
    const int node = nodes_->CameraNodeIndex(r);
    if (node != e.node) {
      e.node = node;
      e.route = node < 0 ? kNoRoute : resolve_(nodes_->NodeId(node));
    }
    return e.route;
  }

 private:
  struct Entry {
    int node = -1;
    int route = kNoRoute;
  };
  const CameraNodes* nodes_;
  Resolve resolve_;
  std::vector<Entry> cache_;
};

}  // namespace mct::daemon
