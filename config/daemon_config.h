// mctrackd.yaml: the live tracking daemon's configuration (keys, types and defaults in
// docs/daemon.md). Plain option structs with defaults; ReadDaemonConfig parses strictly (unknown
// keys and wrong types are errors), loads the calibration and cross-checks it. Every error is one
// line "FILE:LINE: KEY: what", e.g. "mctrackd.yaml:9: cameras[1].backend: unknown backend 'gige'
// (sim, replay, aravis, v4l2, libcamera)". Units: ms / us as named, px, fps.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/base/result.h"
#include "core/markers/detector.h"

namespace mct {

struct LcmOptions {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";            // udpm://, memq:// or file://
  std::string pose_channel_prefix = "MCTRACK_POSE_";              // + object id
  std::string detections_channel_prefix = "MCTRACK_DETECTIONS_";  // + camera id
  std::string status_channel = "MCTRACK_STATUS";
  bool publish_detections = false;
  bool Check(std::string* why = nullptr) const;
};

// Backend parameters (cameras[i].params), one struct per backend. Paths are absolute after
// ReadDaemonConfig (relative ones resolve against the config file's folder).
struct SimBackendOptions {
  std::string preset;      // a capture/sim preset name, or ...
  std::string scene_file;  // ... a scene YAML (exactly one of the two)
  double fps = 0.0;        // 0 = the scene's rate
  int preload_frames = 0;  // > 0: pre-render and cycle this many frames
  uint64_t seed = 1;       // preset randomness
};
struct ReplayBackendOptions {
  std::string path;      // recorded session folder (layout A, config/image_folder.h)
  double fps = 30.0;     // when the session has no timestamps.csv
  bool realtime = true;  // false: as fast as possible, never drops
  bool loop = false;
};
enum class TriggerMode { kSoftware, kHardware };
struct AravisBackendOptions {
  std::string device;  // Aravis device id ("Vendor-Serial") or ...
  std::string serial;  // ... serial number (exactly one of the two)
  TriggerMode trigger = TriggerMode::kSoftware;
  std::optional<double> exposure_us;  // unset: keep the camera's setting
  std::optional<double> gain_db;
};
struct V4l2BackendOptions {
  std::string device;           // /dev/videoN
  std::string format = "GREY";  // GREY, YUYV or MJPG
};
struct LibcameraBackendOptions {
  std::string camera;  // libcamera camera id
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
};

struct DaemonDetectorOptions {
  MarkerDetectorOptions markers;  // dictionary, refinement, inverted
  bool roi_search = true;         // tracking mode: search around predicted markers only
  int full_frame_every_n = 10;    // ... with a full-frame detection every n frames (1 = always)
  // Where those periodic / on-loss full frames run: on a low-priority background thread whose
  // finds are searched in the next frame (no pose waits for them), or inline in the frame.
  bool background_full_frame = true;
  // While tracking, a marker found in the previous frame is refined from its prediction and
  // verified by its modules instead of searched (TrackingDetectorOptions::refine_tracked).
  bool refine_tracked = true;
  bool Check(std::string* why = nullptr) const;
};

enum class DaemonLoss { kNone, kHuber, kCauchy };
struct DaemonTrackerOptions {
  DaemonLoss loss = DaemonLoss::kHuber;
  double loss_px = 2.0;     // robust loss scale (TrackerOptions::loss_scale_px)
  double outlier_px = 2.5;  // TrackerOptions::outlier_threshold_px
  int lost_after_frames = 5;
  bool Check(std::string* why = nullptr) const;
};

struct DaemonFrameSetOptions {
  double tolerance_fraction = 0.25;  // of the frame period, in (0, 0.5)
  double deadline_ms = 50.0;         // wait after a set's first item before emitting it
  bool Check(std::string* why = nullptr) const;
};

enum class LogLevel { kTrace, kDebug, kInfo, kWarn, kError };
const char* LogLevelName(LogLevel level);

struct DaemonOptions {
  std::string config_path;       // as given
  std::string calibration_path;  // resolved
  Calibration calibration;       // loaded and cross-checked
  LcmOptions lcm;
  std::vector<DaemonCameraOptions> cameras;  // non-empty, ids unique and in the calibration
  std::vector<std::string> objects;          // tracked objects; default: all of the calibration
  DaemonDetectorOptions detector;
  DaemonTrackerOptions tracker;
  DaemonFrameSetOptions frame_sets;
  int threads = 0;  // cameras detecting at once (DetectionGate); 0 = no cap
  LogLevel log_level = LogLevel::kInfo;
  double watchdog_stall_ms = 250.0;  // a stage without progress this long stops WATCHDOG=1
  // Value checks only (no files); ReadDaemonConfig also cross-checks the calibration.
  bool Check(std::string* why = nullptr) const;
};

Result<DaemonOptions> ReadDaemonConfig(const std::string& path);

}  // namespace mct
