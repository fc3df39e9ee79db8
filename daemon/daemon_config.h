// mctrackd.yaml: the live tracking daemon's configuration (keys, types and defaults in
// docs/daemon.md). One options tree: the sections embed the core Options structs (TrackerOptions,
// MarkerDetectorOptions, TrackingDetectorOptions, FrameSetAssemblerOptions), whose defaults are
// the config's; the key -> field table with types, ranges and units is in daemon_config.cc
// (strict: mct::bind). Every error is one line "FILE:LINE: KEY: what", e.g. "mctrackd.yaml:9:
// cameras[1].backend: unknown backend 'gige' (sim, replay, aravis, v4l2, libcamera)".
// It lives in daemon/ (library mct_daemon_config) because it embeds capture's assembler options.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "capture/aravis/aravis_source.h"
#include "capture/source/frame_set_assembler.h"
#include "capture/source/sim_source.h"
#include "config/lcm_config.h"
#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/markers/detector.h"
#include "core/markers/roi_detector.h"
#include "core/tracking/tracker_options.h"

namespace mct {

// Backend parameters (cameras[i].params), one struct per backend. Paths are absolute after
// ReadDaemonConfig (relative ones resolve against the config file's folder).
struct SimBackendOptions {
  std::string preset;      // a capture/sim preset name, or ...
  std::string scene_file;  // ... a scene YAML (exactly one of the two)
  double fps = 0.0;        // 0 = the scene's rate
  int preload_frames = 0;  // > 0: pre-render and cycle this many frames
  uint64_t seed = 1;       // preset randomness
  // Shared by all sim cameras: software = one trigger clock for the rig (synchronised frame
  // sets), freerun = each camera on its own clock (frame sets by nearest time stamps).
  capture::SimTrigger trigger = capture::SimTrigger::kSoftware;
  bool realtime_grid = false;  // software: triggers on a CLOCK_REALTIME grid (sim_source.h)
  // Per camera, freerun only: exposure offset from the rig's frame grid, and rate deviation.
  int64_t time_offset_ns = 0;  // key time_offset_ms
  double rate_ppm = 0.0;
};
struct ReplayBackendOptions {
  std::string path;      // recorded session folder (layout A, config/image_folder.h)
  double fps = 30.0;     // when the session has no timestamps.csv
  bool realtime = true;  // false: as fast as possible, never drops
  bool loop = false;
};
// The Aravis backend's keys are capture::AravisOptions' fields, one name each (docs/daemon.md);
// its ROI size is the calibrated camera's.
using TriggerMode = capture::AravisTrigger;
using AravisBackendOptions = capture::AravisOptions;
// Free-running cameras (v4l2, libcamera): width/height default to the calibration's size and
// must equal it; fps is requested from the device and is the frame period of the frame sets
// (equal for every camera of the config).
struct V4l2BackendOptions {
  std::string device;           // /dev/videoN
  std::string format = "GREY";  // GREY, Y16, YUYV or MJPEG (capture/v4l2 V4l2Format names)
  int width = 0;                // 0: the calibration's
  int height = 0;
  double fps = 30.0;
  int buffers = 4;                    // driver MMAP buffers, 4..32
  std::optional<double> exposure_us;  // unset: keep the device's setting
  std::optional<int64_t> gain;        // V4L2_CID_GAIN in the driver's units; unset: keep
};
struct LibcameraBackendOptions {
  std::string camera;         // libcamera camera id (CameraManager::cameras()[i]->id())
  std::string role = "raw";   // stream role: raw or viewfinder
  std::string format = "R8";  // libcamera pixel format name: R8, YUYV, MJPEG
  int width = 0;              // 0: the calibration's
  int height = 0;
  double fps = 30.0;
  int buffers = 4;                    // FrameBufferAllocator buffers (= requests), 2..32
  std::optional<double> exposure_us;  // controls::ExposureTime (with AeEnable off)
  std::optional<double> gain;         // controls::AnalogueGain (a factor, >= 1)
};
using BackendOptions = std::variant<SimBackendOptions, ReplayBackendOptions, AravisBackendOptions,
                                    V4l2BackendOptions, LibcameraBackendOptions>;
// "sim", "replay", "aravis", "v4l2", "libcamera" (the variant's index order).
const char* BackendName(const BackendOptions& backend);

struct DaemonCameraOptions {
  std::string id;  // must be a camera of the calibration
  BackendOptions backend;
  int pool_frames = 8;             // frame pool buffers
  std::optional<int> cpu;          // the camera's detection thread affinity
  std::optional<int> rt_priority;  // SCHED_FIFO 1..99 (the systemd unit caps it at 20)
  // The camera's response (tone curve), linear = 255 (recorded / 255)^response_gamma: the
  // corner estimator linearises the pixels it samples (EdgeLineOptions::response_gamma; the
  // image itself is searched as recorded). `mctrack detect --response-gamma auto` estimates it
  // (the detections header's cameras[].response_gamma) and `recalibrate` writes it to the
  // calibration. Unset: the calibration's (cameras[].response_gamma, 1 if absent).
  std::optional<double> response_gamma;
};

// detector.*: dictionary, refinement, inverted -> markers; full_frame_every_n, refine_tracked ->
// tracking (the daemon sets its full_frame_phase and defer_full_frame per camera).
struct DaemonDetectorOptions {
  MarkerDetectorOptions markers;
  TrackingDetectorOptions tracking;
  bool roi_search = true;  // tracking mode: search around predicted markers only
  // detector.full_frame_search: where the periodic / on-loss full frames run: on a low-priority
  // background thread whose finds are searched in the next frame (no pose waits for them), or
  // inline in the frame.
  bool background_full_frame = true;
};

// role: what this mctrackd does (docs/scale-out.md). kAll: cameras, detection and tracking on
// this host (the single-host service). kDetect: cameras and detection; each frame's detections
// go out as node_detections_t, no tracker. kFuse: the tracker over detections received from
// detection nodes (fuse.cameras) and this host's own cameras, if any.
enum class Role { kAll, kDetect, kFuse };
const char* RoleName(Role role);

// fuse.*: the cameras detection nodes deliver to a `role: fuse` service.
struct FuseOptions {
  std::vector<std::string> cameras;  // calibration camera ids, none of them a local camera
  double fps = 0.0;                  // their frame rate (= the local cameras'); required
  // A node whose messages stopped this long: its cameras are reported gone (status, journal)
  // and the frame sets are made without them until it is heard again.
  double node_timeout_ms = 500.0;
  // Received detections waiting for the tracker thread; when full the oldest is dropped
  // (counted, like the local cameras'). 0: 8 per camera.
  int queue_items = 0;
};
// control.*: the local control socket of `mctrack record` / `mctrack snapshot`
// (daemon/control_socket.h, docs/daemon.md "Recording through the service").
struct DaemonControlOptions {
  // The socket file; "": $RUNTIME_DIRECTORY/control.sock (the unit's RuntimeDirectory=mctrack),
  // and no socket at all when mctrackd runs without a runtime directory.
  std::string socket;
  std::string group = "mctrack";  // operators' group: may connect (must exist)
};
// Where the service opens its socket ("" = none): control.socket, else under $RUNTIME_DIRECTORY.
std::string ServiceControlSocket(const DaemonControlOptions& control);
// Where a client (`mctrack record`) looks for it: control.socket, else under $RUNTIME_DIRECTORY
// when set, else the unit's /run/mctrack/control.sock.
std::string ClientControlSocket(const DaemonControlOptions& control);

enum class LogLevel { kTrace, kDebug, kInfo, kWarn, kError };
const char* LogLevelName(LogLevel level);

struct DaemonOptions {
  std::string config_path;       // as given
  std::string calibration_path;  // resolved
  Calibration calibration;       // loaded and cross-checked
  Role role = Role::kAll;
  std::string node_id;  // node.id: names this service in node messages; default the host name
  // node.ptp_socket: this host's ptp4l management socket (its uds_address), read at 1 Hz and
  // published in node_clock_t (docs/scale-out.md "Clocks"); "": no PTP figure (source none).
  std::string ptp_socket;
  // node.follow_calibration_s (role detect): the fusion node's calibration id (its
  // node_status_t) differing from this node's for this long reloads the calibration file, as
  // SIGHUP does; retried every 10 such periods while they differ. 0: never.
  double follow_calibration_s = 3.0;
  // node.rt_priority (roles detect and fuse): the scale-out threads on a frame's path at
  // SCHED_FIFO 1..99; unset: SCHED_OTHER. Role detect: the thread sending node_detections_t
  // and the predictions' receive threads (ours and LCM's); role fuse: the receive threads of
  // the detection nodes' detections (ours and LCM's). The tracker thread (frame sets, fusion,
  // predictions sent) is tracker.rt_priority's, the cameras' threads cameras[i].rt_priority's.
  std::optional<int> node_rt_priority;
  FuseOptions fuse;  // role fuse only
  LcmOptions lcm;
  // Ids unique and in the calibration; non-empty unless role is fuse (local cameras optional).
  std::vector<DaemonCameraOptions> cameras;
  std::vector<std::string> objects;  // tracked objects; default: all of the calibration
  // No objects list in the config: every object of the calibration, also of each reloaded one
  // (an object added by `mctrack add-object --install` is tracked after the reload).
  bool objects_from_calibration = false;
  DaemonDetectorOptions detector;
  TrackerOptions
      tracker;  // tracker.{loss, loss_px, outlier_px, lost_after_frames, skew_compensation}
  // frame_sets.{tolerance_fraction, deadline_ms}; the service sets num_cameras, frame_period_ns.
  capture::FrameSetAssemblerOptions frame_sets;
  DaemonControlOptions control;
  int threads = 0;  // cameras detecting at once (DetectionGate); 0 = no cap
  // tracker.rt_priority: the tracker thread (frame sets, solve, publish) at SCHED_FIFO 1..99;
  // unset: SCHED_OTHER. With the detection threads real-time and the tracker not, a set's
  // detections wait for whatever else runs on the cores (docs/cameras.md, "Real-time").
  std::optional<int> tracker_rt_priority;
  LogLevel log_level = LogLevel::kInfo;
  double watchdog_stall_ms = 250.0;  // a stage without progress this long stops WATCHDOG=1
  // Cross-field checks and the core structs' Check()s ("key.path: what"); value ranges are in
  // the reader's table. ReadDaemonConfig also cross-checks the calibration.
  bool Check(std::string* why = nullptr) const;
};

Result<DaemonOptions> ReadDaemonConfig(const std::string& path);

// cameras[k]'s response for its corner estimator: its own response_gamma if the config sets it,
// else the calibration's cameras[].response_gamma (1 if the calibration has no such camera).
inline double CameraResponseGamma(const DaemonOptions& o, size_t k) {
  if (o.cameras[k].response_gamma) return *o.cameras[k].response_gamma;
  const int c = o.calibration.CameraIndex(o.cameras[k].id);
  return c >= 0 ? o.calibration.cameras[c].response_gamma : 1.0;
}

}  // namespace mct
