// mctrackd's service: builds the pipeline from a DaemonOptions (cameras -> per-camera frame
// pools -> one detection thread per camera -> tracker thread -> LCM) and supervises it from the
// main thread: signals (SIGTERM/SIGINT stop, SIGHUP reloads the calibration), sd_notify (READY,
// WATCHDOG from the pipeline's health, STATUS), the 1 Hz status message, camera re-arming.
// Ownership: the Service owns every stage; stages borrow each other through raw pointers that
// the Service keeps valid until it has joined them (stop order: cameras, detection, tracker).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "daemon/daemon_config.h"
#include "daemon/pipeline_types.h"

namespace mct::daemon {

class Signals;

struct ServiceRunOptions {
  double run_for_s = 0.0;      // > 0: stop by itself after this long
  Signals* signals = nullptr;  // required: SIGTERM, SIGINT, SIGHUP (daemon/signals.h)
};

// Reads and parses the calibration file once and builds its snapshot for the configured cameras
// and objects, the id from the very bytes parsed (an install renaming a new file in between must
// not give the old calibration the new id); error naming what does not match (start, reload).
// A reload passes the snapshot it replaces: its generation becomes the new one's
// regions_from_generation when RegionsFromGeneration allows it.
Result<std::shared_ptr<const RigSnapshot>> MakeRigSnapshot(const DaemonOptions& options,
                                                           const std::string& calibration_file,
                                                           const RigSnapshot* previous = nullptr);

// `previous.generation` if the detection threads may search where `previous`'s tracker
// predicted the markers for a set detected under `next`: the same cameras, and no marker of
// next's objects that previous's objects lack (the previous tracker never predicts it); else 0.
uint64_t RegionsFromGeneration(const RigSnapshot& previous, const RigSnapshot& next);

class Service {
 public:
  // Everything that can fail before streaming fails here (cameras, detector, LCM URL).
  static Result<std::unique_ptr<Service>> Create(const DaemonOptions& options);
  ~Service();
  // Starts the pipeline, ends the start-up (run.signals->EndStartUp()) and supervises until a
  // stop signal, the run time, or the end of a finite replay; returns the process exit code
  // (0 clean stop, 1 start-up failure).
  int Run(const ServiceRunOptions& run);
  // A SIGHUP reload was still reading its file when Run returned: its thread is abandoned, so
  // the process must end without running static destructors (std::_Exit).
  bool reload_abandoned() const;
  // The cameras' stop (a re-arm or a Stop blocked in the camera driver) did not end within its
  // bound at shutdown: abandoned with the camera group, so the process must end with std::_Exit
  // too (Service::Impl::StopCameras).
  bool cameras_abandoned() const;

 private:
  struct Impl;
  explicit Service(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mct::daemon
