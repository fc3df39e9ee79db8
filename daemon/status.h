// The daemon's 1 Hz health report: the tracker_status_t LCM message (docs/lcm.md) and the
// one-line sd_notify STATUS= text. Supervisor thread only; reads the stages' counters.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daemon/bounded_queue.h"
#include "daemon/camera_group.h"
#include "daemon/daemon_config.h"
#include "daemon/detection_worker.h"
#include "daemon/publisher.h"
#include "daemon/tracking_stage.h"

namespace mct::daemon {

class StatusReporter {
 public:
  // Borrows everything for its lifetime (all owned by the Service).
  StatusReporter(const DaemonOptions* options, CameraGroup* cameras, TrackingStage* tracking,
                 const std::vector<std::unique_ptr<DetectionWorker>>* workers,
                 const BoundedQueue<CameraDetections>* detections, Publisher* publisher);
  bool AllStreaming() const;
  // Publishes the status message for the last `period_ns` and returns the STATUS= text.
  std::string Publish(int64_t period_ns);

 private:
  const DaemonOptions* options_;
  CameraGroup* cameras_;
  TrackingStage* tracking_;
  const std::vector<std::unique_ptr<DetectionWorker>>* workers_;
  const BoundedQueue<CameraDetections>* detections_;
  Publisher* publisher_;
  std::vector<uint64_t> last_frames_;
  uint64_t last_sets_ = 0;
};

}  // namespace mct::daemon
