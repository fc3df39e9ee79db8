// The daemon's cameras: one group per backend family behind one interface (a sim rig shares one
// scene and trigger clock; a replay session shares one recording). Camera k of the group is
// cameras[k] of the daemon config, in config order.
// Ownership: the group owns its sources; camera(k) borrows for the group's lifetime.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "capture/source/camera_source.h"
#include "core/base/result.h"
#include "daemon/daemon_config.h"

namespace mct::daemon {

// The rule for a derived group: its destructor calls JoinRestarts() first. A re-arm thread calls
// the derived class's camera(k) and uses its sources; the base destructor runs after the derived
// part (vtable, sources) is gone, so joining there would let a re-arm still running call a pure
// virtual function or a destroyed source. A group whose re-arm is abandoned (Service: a stop that
// does not end in time) is never destroyed: the process ends with std::_Exit.
class CameraGroup {
 public:
  virtual ~CameraGroup();  // checks the rule above (aborts, naming it, if a re-arm was left)
  virtual int num_cameras() const = 0;
  virtual capture::CameraSource& camera(int k) = 0;
  virtual Status Configure() = 0;
  virtual Status Start() = 0;
  virtual Status Stop() = 0;
  // Nominal frame period (frame-set assembly tolerance and deadlines).
  virtual double fps() const = 0;
  // A finite source (replay without loop) delivered everything: the daemon's job is done.
  virtual bool finished() const { return false; }
  // False for a replay as fast as possible: cameras run unsynchronised and never drop, so frame
  // sets must wait for every camera however far another one ran ahead.
  virtual bool paced() const { return true; }
  // True when the cameras are not triggered together (v4l2, libcamera, aravis `freerun`, sim
  // `trigger: freerun`): frame sets group by nearest time stamps, not by trigger.
  virtual bool free_running() const { return false; }
  // Re-arms one camera after an error (Stop + Start of that source; Start only when a previous
  // re-arm left it `configured`).
  virtual Status RestartCamera(int k);
  // RestartCamera(k) on a thread of its own, returning at once: a gone camera's driver calls
  // block for seconds (Aravis: 5 x 500 ms per GVCP request, opening it ~1 s more), and the
  // supervisor loop (status, the systemd watchdog, signals) and the other cameras' re-arms
  // must not wait for it. False, nothing started, while camera k's previous re-arm runs.
  // `done` gets the result, on that thread.
  bool RestartCameraInBackground(int k, std::function<void(const Status&)> done);
  // Camera k's background re-arm is running (its state is then the re-arm's, not news).
  bool restarting(int k) const;
  // Waits for the re-arms still running; before Stop() at shutdown and in every derived
  // destructor. A re-arm not past its Stop yet does not Start the camera again (a gone camera's
  // open would cost seconds more). rearm_mu_ is not held while joining, so restarting() answers
  // while a re-arm blocks inside a driver.
  void JoinRestarts();

 private:
  struct Rearm {
    std::thread thread;
    std::atomic<bool> running{false};
  };
  std::atomic<bool> no_restart_{false};  // set by JoinRestarts
  mutable std::mutex rearm_mu_;
  std::vector<std::unique_ptr<Rearm>> rearms_;  // by camera, made at the first re-arm
};

// Test-only fault injection, from the environment (documented in docs/daemon.md):
// MCTRACKD_TEST_SIM_STOP_CAMERA="k:n": sim camera k goes silent after n frames;
// "k:n:p": silent from trigger n + j * p on, until re-armed (periodic stop and restart).
// MCTRACKD_TEST_SIM_MOVE_CAMERA="k:n:dx_mm:drot_deg": from trigger n on, sim camera k is
// rendered from a pose moved by dx_mm and turned by drot_deg (capture/source/sim_source.h,
// SimRigOptions::move_camera) while the calibration keeps the old one: a bumped camera.
struct GroupFaults {
  int stop_camera = -1;
  int64_t stop_after_frames = 0;
  int64_t stop_every_frames = 0;
  int move_camera = -1;
  int64_t move_from_trigger = 0;
  double move_mm = 0.0;
  double move_deg = 0.0;
};

// The faults above from MCTRACKD_TEST_SIM_STOP_CAMERA (none when unset): mctrackd and
// `mctrack record` read the same variable.
GroupFaults GroupFaultsFromEnv();

// Builds the group for options.cameras (all of one backend: sim, replay, v4l2 or libcamera).
Result<std::unique_ptr<CameraGroup>> MakeCameraGroup(const DaemonOptions& options,
                                                     const GroupFaults& faults);

}  // namespace mct::daemon
