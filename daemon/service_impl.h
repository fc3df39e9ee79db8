// Service::Impl (daemon/service.h): what the service holds, shared by its two halves: the build,
// control socket and run loop (service.cc), and what the supervisor does between two waits
// (reload, health, camera re-arm, freed memory) with the stop sequence (service_supervise.cc).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/camera_group.h"
#include "daemon/control_socket.h"
#include "daemon/detect_stage.h"
#include "daemon/detection_gate.h"
#include "daemon/detection_worker.h"
#include "daemon/discovery.h"
#include "daemon/frame_trace.h"
#include "daemon/node_clock.h"
#include "daemon/node_receiver.h"
#include "daemon/notify.h"
#include "daemon/publisher.h"
#include "daemon/recorder.h"
#include "daemon/service.h"
#include "daemon/status.h"
#include "daemon/tracking_stage.h"

namespace mct::daemon {

// One SIGHUP reload, read and checked on its own thread: a read that blocks (a FIFO, a hung
// network filesystem) must not keep SIGTERM from stopping the service. The job owns all it
// touches, so a job still blocked at stop can be abandoned. Not in the anonymous namespace:
// Service::Impl holds one (gcc's -Wsubobject-linkage once the file is compiled in a batch).
struct ReloadJob {
  DaemonOptions options;  // a copy: the cameras and objects the snapshot must match
  std::shared_ptr<const RigSnapshot> previous;  // the snapshot in use when the reload began
  std::atomic<bool> done{false};
  std::optional<Result<std::shared_ptr<const RigSnapshot>>> result;  // set before `done`
};

// The cameras' stop at shutdown (Service::Impl::StopCameras), on a thread that may be abandoned:
// it shares only this flag (and the camera group, which is then never destroyed).
struct CameraStopJob {
  std::atomic<bool> done{false};
};

struct Service::Impl {
  DaemonOptions options;
  Notifier notifier;
  std::unique_ptr<CameraGroup> cameras;
  std::unique_ptr<Publisher> publisher;
  std::unique_ptr<BoundedQueue<CameraDetections>> detections;
  std::unique_ptr<PredictionBoard> predictions;
  std::unique_ptr<TrackingStage> tracking;   // role all / fuse
  std::unique_ptr<DetectStage> detect;       // role detect
  std::unique_ptr<NodeReceiver> receiver;    // role fuse
  std::unique_ptr<NodeClockReporter> clock;  // node_clock_t (roles detect, fuse), or null
  int64_t follow_ns = 0;                     // node.follow_calibration_s (role detect)
  std::unique_ptr<Discovery> discovery;      // background full frames (tracking mode), or null
  std::unique_ptr<DetectionGate> gate;       // config `threads`: detections running at once
  std::vector<std::unique_ptr<DetectionWorker>> workers;
  std::unique_ptr<StatusReporter> status;
  std::unique_ptr<Recorder> recorder;      // serves `record` / `snapshot`
  std::unique_ptr<ControlSocket> control;  // or null: no socket (docs/daemon.md)
  std::vector<int64_t> camera_retry_ns;
  std::vector<char> camera_rearming;  // a background re-arm was running at the last look
  std::shared_ptr<ReloadJob> reload;  // in flight, or null
  bool cameras_abandoned = false;     // Shutdown: the cameras' stop did not end in time
  bool reload_again = false;          // a SIGHUP came while `reload` was reading
  int64_t trim_at_ns = 0;             // ReturnFreedMemory due (0: none), see there
  int64_t withheld_ns = 0;            // since when WATCHDOG=1 is withheld (0: it is not)
  // MCTRACKD_TEST_TRACE (daemon/frame_trace.h): each trace and the file it is written to at the
  // stop; empty without the variable.
  std::vector<std::pair<std::string, std::unique_ptr<FrameTrace>>> traces;
  FrameTrace* AddTrace(const std::string& kind, std::vector<std::string> stamps,
                       const RigSnapshot& rig, int n, size_t capacity);

  Status Build();
  Status BuildRoles(const std::shared_ptr<const RigSnapshot>& rig, int n);
  std::shared_ptr<const RigSnapshot> Snapshot() const {
    return tracking ? tracking->snapshot() : detect->snapshot();
  }
  int64_t LastOutputNs() const {
    return tracking ? tracking->counters().last_set_ns.load() : detect->last_sent_ns();
  }
  Status BuildRecorder();
  Status OpenControl();
  void Reload(const std::string& why = "SIGHUP");
  void FinishReload();
  bool Healthy(int64_t now, std::string* why = nullptr) const;
  bool PingWatchdog(int64_t now);  // WATCHDOG=1 if Healthy (true), logs when it is withheld
  void RearmCameras(int64_t now);
  void ScheduleTrim(int64_t now);
  void ReturnFreedMemory(int64_t now);
  void StopCameras();
  void Shutdown();
  ~Impl() {
    if (cameras_abandoned) (void)cameras.release();  // its stop thread may still use it
  }
};

}  // namespace mct::daemon
