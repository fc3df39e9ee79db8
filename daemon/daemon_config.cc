// mctrackd.yaml reader: the key -> field table (types, ranges, units) bound with mct::bind; the
// cross-field checks in DaemonOptions::Check() (messages "key.path: what", mapped back to the
// file line), then the cross-checks against the calibration. Where a key is not the core field's
// name the table row is the one place that maps it: frame_sets.deadline_ms -> deadline_ns (ms),
// detector.full_frame_search -> background_full_frame, watchdog.stall_ms -> watchdog_stall_ms;
// the cameras' params: tables are in daemon_config_backends.cc.
#include "daemon/daemon_config.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include <unistd.h>

#include "binder/binder.h"
#include "config/calibration_io.h"
#include "core/markers/dictionary.h"
#include "daemon/daemon_config_backends.h"

namespace mct {
namespace {

namespace fs = std::filesystem;
using bind::Binder;
using bind::Field;
using bind::Range;
bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}

std::string JoinNames(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& e : v) s += (s.empty() ? "" : ", ") + e;
  return s;
}

std::string CheckBackend(const BackendOptions& b) {
  if (const auto* s = std::get_if<SimBackendOptions>(&b)) {
    if (s->preset.empty() == s->scene_file.empty())
      return "params: give exactly one of preset, scene";
    if (s->trigger != capture::SimTrigger::kFreerun && (s->time_offset_ns != 0 || s->rate_ppm != 0))
      return "params.trigger: time_offset_ms and rate_ppm need trigger: freerun";
    if (s->rate_ppm != 0 && s->preload_frames > 0)
      return "params.rate_ppm: needs preload_frames: 0 (a drifting camera's frames all differ)";
  } else if (const auto* r = std::get_if<ReplayBackendOptions>(&b)) {
    if (r->path.empty()) return "params.path: missing";
  } else if (const auto* g = std::get_if<AravisBackendOptions>(&b)) {
    if (g->device.empty() == g->serial.empty()) return "params: give exactly one of device, serial";
    if (std::string why; !g->Check(&why)) return "params." + why;  // "packet_size: ..."
  } else if (const auto* v = std::get_if<V4l2BackendOptions>(&b)) {
    const std::string& d = v->device;
    if (d.rfind("/dev/video", 0) != 0 || d.size() == 10 ||
        !std::all_of(d.begin() + 10, d.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return "params.device: '" + d + "' is not /dev/videoN";
    if ((v->width == 0) != (v->height == 0))
      return "params: give both width and height, or neither";
  } else if (const auto* l = std::get_if<LibcameraBackendOptions>(&b)) {
    if (l->camera.empty()) return "params.camera: missing";
    if ((l->width == 0) != (l->height == 0))
      return "params: give both width and height, or neither";
  }
  return "";
}

// Free-running backends: the frame period of the frame sets is their common fps.
std::optional<double> FreeRunFps(const BackendOptions& b) {
  if (const auto* v = std::get_if<V4l2BackendOptions>(&b)) return v->fps;
  if (const auto* l = std::get_if<LibcameraBackendOptions>(&b)) return l->fps;
  return std::nullopt;
}

// Sim cameras are driven by one SimRig (one scene, one trigger clock).
bool SameSimRig(const SimBackendOptions& a, const SimBackendOptions& b) {
  return a.preset == b.preset && a.scene_file == b.scene_file && a.fps == b.fps &&
         a.preload_frames == b.preload_frames && a.seed == b.seed && a.trigger == b.trigger &&
         a.realtime_grid == b.realtime_grid;
}

std::string CheckCameras(const std::vector<DaemonCameraOptions>& cameras, bool may_be_empty) {
  if (cameras.empty() && !may_be_empty)
    return "cameras: must be a non-empty list (only role fuse may have no local camera)";
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const std::string key = "cameras[" + std::to_string(i) + "]";
    if (cameras[i].id.empty()) return key + ".id: empty camera id";
    if (std::string w = CheckBackend(cameras[i].backend); !w.empty()) return key + "." + w;
    auto [it, fresh] = seen.emplace(cameras[i].id, i);
    if (!fresh)
      return key + ".id: duplicate camera id '" + cameras[i].id + "' (also cameras[" +
             std::to_string(it->second) + "])";
    if (auto fps = FreeRunFps(cameras[i].backend); fps && i > 0) {
      const auto first = FreeRunFps(cameras[0].backend);
      if (first && *first != *fps)
        return key +
               ".params.fps: free-running cameras share one frame period; fps must equal "
               "cameras[0]'s";
    }
    // One trigger clock per config: frame sets group either by trigger or by nearest stamps.
    const auto* gv = std::get_if<AravisBackendOptions>(&cameras[i].backend);
    const auto* gv0 = std::get_if<AravisBackendOptions>(&cameras[0].backend);
    if (gv && gv0 && i > 0 && (gv->trigger != gv0->trigger || gv->fps != gv0->fps))
      return key +
             ".params: Aravis cameras run one trigger mode at one rate; trigger and fps must "
             "equal cameras[0]'s";
    const auto* sim = std::get_if<SimBackendOptions>(&cameras[i].backend);
    for (size_t k = 0; sim && k < i; ++k)
      if (const auto* first = std::get_if<SimBackendOptions>(&cameras[k].backend)) {
        if (!SameSimRig(*sim, *first))
          return key +
                 ".params: sim cameras share one scene and trigger; preset, scene, fps, "
                 "preload_frames, seed, trigger and realtime_grid must equal cameras[" +
                 std::to_string(k) + "]'s";
        break;
      }
  }
  return "";
}

}  // namespace

const char* BackendName(const BackendOptions& backend) { return kBackends[backend.index()]; }

const char* RoleName(Role role) {
  static const char* kNames[] = {"all", "detect", "fuse"};
  return kNames[static_cast<int>(role)];
}

const char* LogLevelName(LogLevel level) {
  static const char* kNames[] = {"trace", "debug", "info", "warn", "error"};
  return kNames[static_cast<int>(level)];
}

bool DaemonOptions::Check(std::string* why) const {
  std::string w;
  if (!lcm.Check(&w)) return Fail(why, "lcm." + w);
  if (control.group.empty()) return Fail(why, "control.group: empty");
  if (control.socket.size() >= 108)  // sockaddr_un::sun_path
    return Fail(why, "control.socket: longer than a unix socket path may be (107 bytes)");
  if (w = CheckCameras(cameras, role == Role::kFuse); !w.empty()) return Fail(why, w);
  if (node_id.empty() || node_id.size() > 64) return Fail(why, "node.id: must have 1..64 chars");
  if (role == Role::kAll && node_rt_priority)
    return Fail(why,
                "node.rt_priority: role all has no node threads (tracker.rt_priority and "
                "cameras[i].rt_priority are its real-time threads)");
  if (role == Role::kFuse) {
    if (fuse.cameras.empty()) return Fail(why, "fuse.cameras: role fuse needs cameras to receive");
    if (!(fuse.fps > 0.0)) return Fail(why, "fuse.fps: role fuse needs the cameras' frame rate");
    for (size_t i = 0; i < fuse.cameras.size(); ++i) {
      const std::string key = "fuse.cameras[" + std::to_string(i) + "]";
      for (size_t j = 0; j < i; ++j)
        if (fuse.cameras[j] == fuse.cameras[i])
          return Fail(why, key + ": duplicate camera id '" + fuse.cameras[i] + "'");
      for (const DaemonCameraOptions& c : cameras)
        if (c.id == fuse.cameras[i])
          return Fail(why, key + ": camera '" + c.id + "' is a local camera (cameras) too");
    }
  } else if (!fuse.cameras.empty()) {
    return Fail(why, "fuse.cameras: only for role fuse");
  }
  std::set<std::string> objs;
  for (size_t i = 0; i < objects.size(); ++i)
    if (!objs.insert(objects[i]).second)
      return Fail(why, "objects[" + std::to_string(i) + "]: duplicate object '" + objects[i] + "'");
  if (!DictionaryIdFromName(detector.markers.dictionary))
    return Fail(why, "detector.dictionary: unknown marker dictionary '" +
                         detector.markers.dictionary + "'");
  if (!detector.markers.Check(&w)) return Fail(why, "detector: " + w);
  if (!detector.tracking.Check(&w)) return Fail(why, "detector: " + w);
  if (!tracker.Check(&w)) return Fail(why, "tracker: " + w);
  if (tracker.auto_heal && !tracker.bump_detector.enabled)
    return Fail(why,
                "tracker.auto_heal: needs tracker.bump_detector.enabled (it heals the "
                "cameras the detector finds moved)");
  capture::FrameSetAssemblerOptions sets = frame_sets;
  sets.num_cameras = std::max<int>(1, static_cast<int>(cameras.size() + fuse.cameras.size()));
  if (!sets.Check(&w)) return Fail(why, "frame_sets: " + w);
  return true;
}

namespace {

#define MCT_TRY(expr) \
  if (auto st_ = (expr); !st_.ok()) return st_.error()

class DaemonYamlReader {
 public:
  explicit DaemonYamlReader(const Binder& b) : b_(b), root_(b.root()) {}

  Error FailCheck(const std::string& why) const { return b_.FailPath(why); }
  std::string Resolve(const std::string& p) const {
    if (p.empty() || fs::path(p).is_absolute()) return p;
    return (fs::path(b_.path()).parent_path() / p).lexically_normal().string();
  }

  Status Top(DaemonOptions* o) const;
  Status Camera(const YAML::Node& n, const std::string& key, DaemonCameraOptions* c) const;
  std::vector<Field> Sections(DaemonOptions* o) const;
  Status CrossCheck(DaemonOptions* o) const;
  Status CheckFreeRunSize(const std::string& key, const mct::Camera& calibrated,
                          DaemonCameraOptions* cam) const;

 private:
  const Binder& b_;
  YAML::Node root_;
};

Status DaemonYamlReader::Camera(const YAML::Node& n, const std::string& key,
                                DaemonCameraOptions* c) const {
  const Binder& b = b_;
  int backend = -1;
  std::vector<std::pair<std::string, int>> names;
  for (int i = 0; i < 5; ++i) names.emplace_back(kBackends[i], i);
  MCT_TRY(
      b.Map(n, key,
            {Binder::Required(b.String("id", &c->id)),
             Binder::Required(b.Choice("backend", &backend, names, "backend")),
             b.Custom("params", [](const YAML::Node&, const std::string&) { return OkStatus(); }),
             b.Integer("pool_frames", &c->pool_frames, 2, 1024),
             b.Integer("cpu", &c->cpu, 0, 4095, "a CPU number"),
             b.Integer("rt_priority", &c->rt_priority, 1, 99, "a SCHED_FIFO priority"),
             b.Number("response_gamma", &c->response_gamma, Range::Closed(0.2, 5.0))}));
  return BindBackendParams(
      b, n["params"], key + ".params", backend, [this](const std::string& p) { return Resolve(p); },
      &c->backend);
}

// tracker.bump_detector: the keys are BumpDetectorOptions' fields (core/tracking/bump_detector.h).
Field BumpDetectorField(const Binder& b, BumpDetectorOptions* d) {
  return b.Custom("bump_detector", [&b, d](const YAML::Node& n, const std::string& k) {
    return b.Map(
        n, k,
        {b.Boolean("enabled", &d->enabled), b.Integer("warmup_samples", &d->warmup_samples, 1),
         b.Number("drift", &d->drift, Range::AtLeast(0), "baselines"),
         b.Number("threshold", &d->threshold, Range::Above(0), "baselines"),
         b.Number("max_increment", &d->max_increment, Range::Above(0), "baselines"),
         b.Number("clear_after_s", &d->clear_after_s, Range::AtLeast(0), "s"),
         b.Number("min_baseline_px", &d->min_baseline_px, Range::Above(0), "px"),
         b.Number("max_baseline_px", &d->max_baseline_px, Range::Above(0), "px"),
         b.Number("baseline_time_s", &d->baseline_time_s, Range::Above(0), "s"),
         b.Number("current_time_s", &d->current_time_s, Range::Above(0), "s")});
  });
}

std::vector<Field> DaemonYamlReader::Sections(DaemonOptions* o) const {
  const Binder& b = b_;
  auto section = [this](const char* key, std::function<std::vector<Field>()> fields) {
    return b_.Custom(key, [this, fields](const YAML::Node& n, const std::string& k) {
      return b_.Map(n, k, fields());
    });
  };
  return {b.Custom("lcm",
                   [this, o](const YAML::Node& n, const std::string& k) {
                     return BindLcmOptions(b_, n, k, &o->lcm);
                   }),
          section("detector",
                  [this, o] {
                    DaemonDetectorOptions& d = o->detector;
                    return std::vector<Field>{
                        b_.String("dictionary", &d.markers.dictionary),
                        b_.Choice("refinement", &d.markers.refinement,
                                  {{"edge-lines", CornerRefinement::kEdgeLines},
                                   {"subpix", CornerRefinement::kSubpix},
                                   {"contour", CornerRefinement::kContour},
                                   {"none", CornerRefinement::kNone}},
                                  "corner refinement"),
                        b_.Boolean("inverted", &d.markers.inverted),
                        b_.Boolean("rescue_rejected", &d.markers.rescue_rejected),
                        b_.Boolean("rescue_clear", &d.markers.rescue_clear),
                        b_.Boolean("roi_search", &d.roi_search),
                        b_.Integer("full_frame_every_n", &d.tracking.full_frame_every_n, 1),
                        b_.Choice("full_frame_search", &d.background_full_frame,
                                  {{"background", true}, {"inline", false}}, "full-frame search"),
                        b_.Boolean("refine_tracked", &d.tracking.refine_tracked)};
                  }),
          section("tracker",
                  [this, o] {
                    TrackerOptions& t = o->tracker;
                    return std::vector<Field>{
                        b_.Choice("loss", &t.loss,
                                  {{"none", RobustLoss::kNone},
                                   {"huber", RobustLoss::kHuber},
                                   {"cauchy", RobustLoss::kCauchy}},
                                  "robust loss"),
                        b_.Number("loss_px", &t.loss_px, Range::Above(0), "px"),
                        b_.Number("outlier_px", &t.outlier_px, Range::Above(0), "px"),
                        b_.Integer("lost_after_frames", &t.lost_after_frames, 1),
                        b_.Number("velocity_restart_factor", &t.velocity_restart_factor,
                                  Range::AtLeast(0), "(0: off)"),
                        b_.Boolean("skew_compensation", &t.skew_compensation),
                        BumpDetectorField(b_, &t.bump_detector),
                        b_.Boolean("auto_heal", &t.auto_heal),
                        b_.Integer("rt_priority", &o->tracker_rt_priority, 1, 99,
                                   "a SCHED_FIFO priority")};
                  }),
          section("frame_sets",
                  [this, o] {
                    capture::FrameSetAssemblerOptions& f = o->frame_sets;
                    return std::vector<Field>{
                        b_.Number("tolerance_fraction", &f.tolerance_fraction, Range::Open(0, 0.5),
                                  "of the frame period, so that frame sets cannot overlap"),
                        b_.Scaled("deadline_ms", &f.deadline_ns, 1e6, Range::Above(0), "ms")};
                  }),
          section("control",
                  [this, o] {
                    return std::vector<Field>{b_.String("socket", &o->control.socket),
                                              b_.String("group", &o->control.group)};
                  }),
          section("watchdog",
                  [this, o] {
                    return std::vector<Field>{
                        b_.Number("stall_ms", &o->watchdog_stall_ms, Range::Above(0), "ms")};
                  }),
          b.Choice("role", &o->role,
                   {{"all", Role::kAll}, {"detect", Role::kDetect}, {"fuse", Role::kFuse}}, "role"),
          section("node",
                  [this, o] {
                    return std::vector<Field>{
                        b_.String("id", &o->node_id), b_.String("ptp_socket", &o->ptp_socket),
                        b_.Number("follow_calibration_s", &o->follow_calibration_s,
                                  Range::AtLeast(0), "s"),
                        b_.Integer("rt_priority", &o->node_rt_priority, 1, 99, "SCHED_FIFO")};
                  }),
          section("fuse",
                  [this, o] {
                    FuseOptions& f = o->fuse;
                    return std::vector<Field>{
                        b_.Custom("cameras",
                                  [this, &f](const YAML::Node& n, const std::string& k) {
                                    return BindIdList(b_, n, k, &f.cameras);
                                  }),
                        b_.Number("fps", &f.fps, Range::AboveUpTo(0, kMaxFps), "Hz"),
                        b_.Number("node_timeout_ms", &f.node_timeout_ms, Range::Above(0), "ms"),
                        b_.Integer("queue_items", &f.queue_items, 0, 1 << 20)};
                  }),
          b.Integer("threads", &o->threads, 0, 256),
          b.Choice("log_level", &o->log_level,
                   {{"trace", LogLevel::kTrace},
                    {"debug", LogLevel::kDebug},
                    {"info", LogLevel::kInfo},
                    {"warn", LogLevel::kWarn},
                    {"error", LogLevel::kError}},
                   "log level")};
}

Status DaemonYamlReader::Top(DaemonOptions* o) const {
  const Binder& b = b_;
  if (!root_.IsMap()) return b.Fail(root_, "", "not a mctrackd config (expected a mapping)");
  {  // node.id default: the host name (an explicit '' is an error, see Check)
    char host[256] = {};
    o->node_id = gethostname(host, sizeof(host) - 1) == 0 && host[0] ? host : "mctrackd";
  }
  std::vector<Field> fields = {Binder::Required(b.String("calibration", &o->calibration_path))};
  fields.push_back(
      Binder::Required(b.Custom("cameras", [&](const YAML::Node& n, const std::string& key) {
        // May be empty (role fuse: no local camera); Check() says "no cameras" otherwise.
        return b.List(n, key, 0, [&](const YAML::Node& e, const std::string& k, size_t) {
          o->cameras.emplace_back();
          return Camera(e, k, &o->cameras.back());
        });
      })));
  fields.push_back(b.Custom("objects", [&](const YAML::Node& n, const std::string& key) {
    return BindIdList(b, n, key, &o->objects);
  }));
  for (Field& f : Sections(o)) fields.push_back(std::move(f));
  MCT_TRY(b.Map(root_, "", fields));
  o->calibration_path = Resolve(o->calibration_path);
  if (!o->control.socket.empty()) o->control.socket = Resolve(o->control.socket);
  if (std::string why; !o->Check(&why)) return FailCheck(why);
  return CrossCheck(o);
}

// A free-running camera's image size is the calibration's: defaulted from it, or equal to it.
Status DaemonYamlReader::CheckFreeRunSize(const std::string& key, const mct::Camera& calibrated,
                                          DaemonCameraOptions* cam) const {
  auto check = [&](int* w, int* h) -> Status {
    if (*w == 0) {
      *w = calibrated.width;
      *h = calibrated.height;
    } else if (*w != calibrated.width || *h != calibrated.height) {
      return FailCheck(key + ".params.width: " + std::to_string(*w) + "x" + std::to_string(*h) +
                       " is not the calibrated size of camera '" + cam->id + "' (" +
                       std::to_string(calibrated.width) + "x" + std::to_string(calibrated.height) +
                       ")");
    }
    return OkStatus();
  };
  if (auto* v = std::get_if<V4l2BackendOptions>(&cam->backend)) return check(&v->width, &v->height);
  if (auto* l = std::get_if<LibcameraBackendOptions>(&cam->backend))
    return check(&l->width, &l->height);
  return OkStatus();
}

Status DaemonYamlReader::CrossCheck(DaemonOptions* o) const {
  const YAML::Node& r = root_;
  auto cal = ReadCalibration(o->calibration_path);
  if (!cal.ok()) return b_.Fail(r["calibration"], "calibration", cal.error().message);
  o->calibration = std::move(*cal);
  const Calibration& c = o->calibration;
  std::vector<std::string> cam_ids, obj_ids;
  for (const auto& cc : c.cameras) cam_ids.push_back(cc.camera.id);
  for (const auto& ob : c.objects) obj_ids.push_back(ob.id);
  for (size_t i = 0; i < o->cameras.size(); ++i) {
    const auto& cam = o->cameras[i];
    const std::string key = "cameras[" + std::to_string(i) + "]";
    if (c.CameraIndex(cam.id) < 0)
      return FailCheck(key + ".id: camera '" + cam.id + "' is not in the calibration (" +
                       JoinNames(cam_ids) + ")");
    if (o->lcm.detections_channel_prefix.size() + cam.id.size() > kMaxLcmChannel)
      return FailCheck("lcm.detections_channel_prefix: channel for camera '" + cam.id +
                       "' is longer than 63 chars");
    const auto* sim = std::get_if<SimBackendOptions>(&cam.backend);
    if (sim && !sim->scene_file.empty() && !fs::is_regular_file(sim->scene_file))
      return FailCheck(key + ".params.scene: no such file '" + sim->scene_file + "'");
    const auto* rep = std::get_if<ReplayBackendOptions>(&cam.backend);
    if (rep && !fs::is_directory(rep->path))
      return FailCheck(key + ".params.path: no such folder '" + rep->path + "'");
    MCT_TRY(CheckFreeRunSize(key, c.cameras[c.CameraIndex(cam.id)].camera, &o->cameras[i]));
  }
  for (size_t i = 0; i < o->fuse.cameras.size(); ++i) {
    const std::string& id = o->fuse.cameras[i];
    if (c.CameraIndex(id) < 0)
      return FailCheck("fuse.cameras[" + std::to_string(i) + "]: camera '" + id +
                       "' is not in the calibration (" + JoinNames(cam_ids) + ")");
    if (o->lcm.node_detections_channel_prefix.size() + id.size() > kMaxLcmChannel)
      return FailCheck("lcm.node_detections_channel_prefix: channel for camera '" + id +
                       "' is longer than 63 chars");
  }
  if (c.objects.empty())
    return b_.Fail(r["calibration"], "calibration",
                   "'" + o->calibration_path + "' has no objects to track");
  for (size_t i = 0; i < o->objects.size(); ++i)
    if (std::find(obj_ids.begin(), obj_ids.end(), o->objects[i]) == obj_ids.end())
      return FailCheck("objects[" + std::to_string(i) + "]: object '" + o->objects[i] +
                       "' is not in the calibration (" + JoinNames(obj_ids) + ")");
  if (o->objects.empty()) {
    o->objects = obj_ids;
    o->objects_from_calibration = true;
  }
  // A marker id on two objects would make every detection of it ambiguous.
  const int dict_size =
      GetDictionary(*DictionaryIdFromName(o->detector.markers.dictionary))->bytesList.rows;
  std::map<int, std::string> owner;
  for (const auto& ob : c.objects) {
    for (const auto& m : ob.markers) {
      auto [it, fresh] = owner.emplace(m.id, ob.id);
      if (!fresh)
        return b_.Fail(r["calibration"], "calibration",
                       "marker " + std::to_string(m.id) + " is on both objects '" + it->second +
                           "' and '" + ob.id + "' in '" + o->calibration_path + "'");
      if (m.id >= dict_size)
        return FailCheck("detector.dictionary: marker " + std::to_string(m.id) + " of object '" +
                         ob.id + "' is outside " + o->detector.markers.dictionary + " (ids 0.." +
                         std::to_string(dict_size - 1) + ")");
    }
    if (o->lcm.pose_channel_prefix.size() + ob.id.size() > kMaxLcmChannel)
      return FailCheck("lcm.pose_channel_prefix: channel for object '" + ob.id +
                       "' is longer than 63 chars");
  }
  return OkStatus();
}

#undef MCT_TRY

}  // namespace

std::string ServiceControlSocket(const DaemonControlOptions& control) {
  if (!control.socket.empty()) return control.socket;
  const char* run = std::getenv("RUNTIME_DIRECTORY");  // systemd: colon-separated, ours first
  if (!run || !*run) return "";
  const std::string dir(run);
  return dir.substr(0, dir.find(':')) + "/control.sock";
}

std::string ClientControlSocket(const DaemonControlOptions& control) {
  const std::string s = ServiceControlSocket(control);
  return s.empty() ? "/run/mctrack/control.sock" : s;
}

Result<DaemonOptions> ReadDaemonConfig(const std::string& path) {
  auto b = Binder::Load(path);
  if (!b.ok()) return b.error();
  DaemonOptions o;
  o.config_path = path;
  try {
    if (auto st = DaemonYamlReader(*b).Top(&o); !st.ok()) return st.error();
  } catch (const YAML::Exception& e) {
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  return o;
}

}  // namespace mct
