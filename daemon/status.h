// The daemon's 1 Hz health report: the tracker_status_t LCM message (docs/lcm.md) and the
// one-line sd_notify STATUS= text. Supervisor thread only; reads the stages' counters.
// Scale-out (docs/scale-out.md): role detect publishes node_status_t (its cameras) instead of
// tracker_status_t; role fuse adds the received cameras to tracker_status_t and publishes
// node_status_t with its view of each detection node.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daemon/bounded_queue.h"
#include "daemon/camera_group.h"
#include "daemon/daemon_config.h"
#include "daemon/detect_stage.h"
#include "daemon/detection_worker.h"
#include "daemon/node_receiver.h"
#include "daemon/publisher.h"
#include "daemon/stats.h"
#include "daemon/tracking_stage.h"
#include "mctrack/camera_status_t.hpp"

namespace mct::daemon {

class StatusReporter {
 public:
  // Borrows everything for its lifetime (all owned by the Service).
  StatusReporter(const DaemonOptions* options, CameraGroup* cameras, TrackingStage* tracking,
                 const std::vector<std::unique_ptr<DetectionWorker>>* workers,
                 const BoundedQueue<CameraDetections>* detections, Publisher* publisher,
                 const DetectStage* detect = nullptr, NodeReceiver* receiver = nullptr);
  // Every camera streams: the local ones, and each received one heard within the timeout.
  bool AllStreaming() const;
  // Every local camera streams but waits for a hardware trigger, confirmed by its backend
  // within the last 3 s (capture::CameraSource::waiting): no frame set is expected. False
  // without local cameras.
  bool AllWaiting(int64_t now_ns) const;
  // Each supervisor loop: the detection nodes' changes go to the journal at once.
  void Supervise(int64_t now_ns);
  // Per daemon camera: frames no frame set could take (0 without a tracker).
  std::vector<uint64_t> LateFrames() const;
  // Publishes the status message for the last `period_ns` and returns the STATUS= text.
  std::string Publish(int64_t period_ns);

 private:
  const DaemonOptions* options_;
  CameraGroup* cameras_;
  TrackingStage* tracking_;
  const std::vector<std::unique_ptr<DetectionWorker>>* workers_;
  const BoundedQueue<CameraDetections>* detections_;
  Publisher* publisher_;
  const DetectStage* detect_;
  NodeReceiver* receiver_;
  std::string nodes_text_;  // the last Supervise()'s, for the status line
  mctrack::camera_status_t LocalCamera(int k, double period_s, int* queued_frames);
  std::string PublishDetectNode(double period_s);
  std::vector<uint64_t> last_frames_;
  uint64_t last_sets_ = 0;
};

}  // namespace mct::daemon
