// mctrackd.yaml reader: structure and types here (unknown keys, wrong types, enum names), value
// ranges in the Check() methods (messages "key.path: what", mapped back to the file line), then
// file cross-checks against the calibration.
#include "config/daemon_config.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include <yaml-cpp/yaml.h>

#include "config/calibration_io.h"
#include "config/format_util.h"
#include "core/markers/dictionary.h"

namespace mct {
namespace {

namespace fs = std::filesystem;
constexpr size_t kMaxLcmChannel = 63;  // LCM_MAX_CHANNEL_NAME_LENGTH
const char* const kBackends[] = {"sim", "replay", "aravis", "v4l2", "libcamera"};  // variant order

bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}
bool Finite(double v) { return std::isfinite(v); }

std::string JoinNames(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& e : v) s += (s.empty() ? "" : ", ") + e;
  return s;
}

// udpm://A.B.C.D:PORT?opts with A.B.C.D multicast (224.0.0.0/4); memq://; file://PATH.
bool CheckLcmUrl(const std::string& url, std::string* why) {
  const std::string bad = "'" + url + "': ";
  if (url.rfind("memq://", 0) == 0) return true;
  if (url.rfind("file://", 0) == 0) {
    if (url.size() == 7 || url[7] == '?') return Fail(why, bad + "file:// needs a path");
    return true;
  }
  if (url.rfind("udpm://", 0) != 0)
    return Fail(why, bad + "unsupported scheme (udpm://, memq://, file://)");
  const std::string hostport = url.substr(7, url.find('?') - 7);
  if (hostport.empty()) return true;  // LCM's default group and port
  int a[4] = {0, 0, 0, 0}, port = 7667;
  char tail = 0;
  const size_t colon = hostport.find(':');
  const std::string host = hostport.substr(0, colon);
  if (std::sscanf(host.c_str(), "%d.%d.%d.%d%c", &a[0], &a[1], &a[2], &a[3], &tail) != 4 ||
      std::any_of(a, a + 4, [](int b) { return b < 0 || b > 255; }) || a[0] < 224 || a[0] > 239)
    return Fail(why, bad + "udpm:// needs an IPv4 multicast group (224.0.0.0 - 239.255.255.255)");
  if (colon != std::string::npos &&
      (std::sscanf(hostport.c_str() + colon + 1, "%d%c", &port, &tail) != 1 || port < 1 ||
       port > 65535))
    return Fail(why, bad + "port must be in 1..65535");
  return true;
}

std::string CheckBackend(const BackendOptions& b) {
  if (const auto* s = std::get_if<SimBackendOptions>(&b)) {
    if (s->preset.empty() == s->scene_file.empty())
      return "params: give exactly one of preset, scene";
    if (!Finite(s->fps) || s->fps < 0.0) return "params.fps: must be >= 0 (0 = the scene's rate)";
    if (s->preload_frames < 0) return "params.preload_frames: must be >= 0";
  } else if (const auto* r = std::get_if<ReplayBackendOptions>(&b)) {
    if (r->path.empty()) return "params.path: missing";
    if (!Finite(r->fps) || !(r->fps > 0.0)) return "params.fps: must be > 0";
  } else if (const auto* g = std::get_if<AravisBackendOptions>(&b)) {
    if (g->device.empty() == g->serial.empty()) return "params: give exactly one of device, serial";
    if (g->exposure_us && (!Finite(*g->exposure_us) || !(*g->exposure_us > 0.0)))
      return "params.exposure_us: must be > 0";
    if (g->gain_db && (!Finite(*g->gain_db) || *g->gain_db < 0.0))
      return "params.gain: must be >= 0 (dB)";
  } else if (const auto* v = std::get_if<V4l2BackendOptions>(&b)) {
    const std::string& d = v->device;
    if (d.rfind("/dev/video", 0) != 0 || d.size() == 10 ||
        !std::all_of(d.begin() + 10, d.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return "params.device: '" + d + "' is not /dev/videoN";
    if (v->format != "GREY" && v->format != "YUYV" && v->format != "MJPG")
      return "params.format: unknown format '" + v->format + "' (GREY, YUYV, MJPG)";
  } else if (std::get<LibcameraBackendOptions>(b).camera.empty()) {
    return "params.camera: missing";
  }
  return "";
}

std::string CheckCamera(const DaemonCameraOptions& c) {
  if (c.id.empty()) return "id: empty camera id";
  if (std::string why = CheckBackend(c.backend); !why.empty()) return why;
  if (c.pool_frames < 2 || c.pool_frames > 1024) return "pool_frames: must be in 2..1024";
  if (c.cpu && (*c.cpu < 0 || *c.cpu > 4095)) return "cpu: must be a CPU number in 0..4095";
  if (c.rt_priority && (*c.rt_priority < 1 || *c.rt_priority > 99))
    return "rt_priority: must be a SCHED_FIFO priority in 1..99";
  return "";
}

// Sim cameras are driven by one SimRig (one scene, one trigger clock).
bool SameSimRig(const SimBackendOptions& a, const SimBackendOptions& b) {
  return a.preset == b.preset && a.scene_file == b.scene_file && a.fps == b.fps &&
         a.preload_frames == b.preload_frames && a.seed == b.seed;
}

}  // namespace

const char* BackendName(const BackendOptions& backend) { return kBackends[backend.index()]; }

const char* LogLevelName(LogLevel level) {
  static const char* kNames[] = {"trace", "debug", "info", "warn", "error"};
  return kNames[static_cast<int>(level)];
}

bool LcmOptions::Check(std::string* why) const {
  if (std::string w; !CheckLcmUrl(url, &w)) return Fail(why, "url: " + w);
  if (pose_channel_prefix.empty()) return Fail(why, "pose_channel_prefix: empty");
  if (detections_channel_prefix.empty()) return Fail(why, "detections_channel_prefix: empty");
  if (status_channel.empty() || status_channel.size() > kMaxLcmChannel)
    return Fail(why, "status_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  return true;
}

bool DaemonDetectorOptions::Check(std::string* why) const {
  if (!DictionaryIdFromName(markers.dictionary))
    return Fail(why, "dictionary: unknown marker dictionary '" + markers.dictionary + "'");
  if (std::string w; !markers.Check(&w)) return Fail(why, w);
  if (full_frame_every_n < 1) return Fail(why, "full_frame_every_n: must be >= 1");
  return true;
}

bool DaemonTrackerOptions::Check(std::string* why) const {
  if (!Finite(loss_px) || !(loss_px > 0.0)) return Fail(why, "loss_px: must be > 0");
  if (!Finite(outlier_px) || !(outlier_px > 0.0)) return Fail(why, "outlier_px: must be > 0");
  if (lost_after_frames < 1) return Fail(why, "lost_after_frames: must be >= 1");
  return true;
}

bool DaemonFrameSetOptions::Check(std::string* why) const {
  if (!(tolerance_fraction > 0.0 && tolerance_fraction < 0.5))
    return Fail(why, "tolerance_fraction: must be in (0, 0.5) so that frame sets cannot overlap");
  if (!Finite(deadline_ms) || !(deadline_ms > 0.0)) return Fail(why, "deadline_ms: must be > 0");
  return true;
}

bool DaemonOptions::Check(std::string* why) const {
  std::string w;
  if (!lcm.Check(&w)) return Fail(why, "lcm." + w);
  if (cameras.empty()) return Fail(why, "cameras: no cameras");
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const std::string key = "cameras[" + std::to_string(i) + "]";
    if (w = CheckCamera(cameras[i]); !w.empty()) return Fail(why, key + "." + w);
    auto [it, fresh] = seen.emplace(cameras[i].id, i);
    if (!fresh)
      return Fail(why, key + ".id: duplicate camera id '" + cameras[i].id + "' (also cameras[" +
                           std::to_string(it->second) + "])");
    const auto* sim = std::get_if<SimBackendOptions>(&cameras[i].backend);
    for (size_t k = 0; sim && k < i; ++k)
      if (const auto* first = std::get_if<SimBackendOptions>(&cameras[k].backend)) {
        if (!SameSimRig(*sim, *first))
          return Fail(why, key +
                               ".params: sim cameras share one scene and trigger; preset, "
                               "scene, fps, preload_frames and seed must equal cameras[" +
                               std::to_string(k) + "]'s");
        break;
      }
  }
  std::set<std::string> objs;
  for (size_t i = 0; i < objects.size(); ++i)
    if (!objs.insert(objects[i]).second)
      return Fail(why, "objects[" + std::to_string(i) + "]: duplicate object '" + objects[i] + "'");
  if (!detector.Check(&w)) return Fail(why, "detector." + w);
  if (!tracker.Check(&w)) return Fail(why, "tracker." + w);
  if (!frame_sets.Check(&w)) return Fail(why, "frame_sets." + w);
  if (threads < 0 || threads > 256)
    return Fail(why, "threads: must be in 0..256 (0 = no cap on concurrent detections)");
  if (!Finite(watchdog_stall_ms) || !(watchdog_stall_ms > 0.0))
    return Fail(why, "watchdog.stall_ms: must be > 0");
  return true;
}

namespace {

class DaemonYamlReader {
 public:
  DaemonYamlReader(std::string path, YAML::Node root) : path_(std::move(path)), root_(root) {}

  Error Fail(const YAML::Node& at, const std::string& key, const std::string& what) const {
    // Appended piecewise: GCC 12 -O3 reports a false -Wrestrict for ":" + std::to_string(...).
    std::string loc = path_;
    if (at.IsDefined() && !at.Mark().is_null()) {
      loc += ':';
      loc += std::to_string(at.Mark().line + 1);
    }
    return MakeError(loc + ": " + key + ": " + what);
  }
  // why = "key.path[i].x: what" from a Check(): the line is that of the deepest node found.
  Error FailCheck(const std::string& why) const {
    const size_t colon = why.find(": ");
    const std::string key = why.substr(0, colon);
    YAML::Node n = root_;
    size_t i = 0;
    while (i < key.size()) {
      const size_t end = key.find_first_of(".[", i + 1);
      std::string tok = key.substr(i, end == std::string::npos ? std::string::npos : end - i);
      i = end == std::string::npos ? key.size() : end;
      if (tok[0] == '.') tok.erase(0, 1);
      YAML::Node next;
      if (tok[0] == '[') {
        const size_t k = std::stoul(tok.substr(1));
        if (n.IsSequence() && k < n.size()) next.reset(static_cast<const YAML::Node&>(n)[k]);
        i += 1;  // ']'
      } else if (n.IsMap() && static_cast<const YAML::Node&>(n)[tok]) {
        next.reset(static_cast<const YAML::Node&>(n)[tok]);
      }
      if (!next.IsDefined()) break;
      n.reset(next);
    }
    return Fail(n, key, colon == std::string::npos ? "invalid" : why.substr(colon + 2));
  }
  Status Keys(const YAML::Node& n, const std::string& key, const std::vector<std::string>& keys,
              const std::string& context = "") const {
    if (!n.IsMap()) return Fail(n, key, "must be a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.Scalar();
      if (std::find(keys.begin(), keys.end(), k) == keys.end())
        return Fail(kv.first, Join(key, k), "unknown key" + context + " (" + JoinNames(keys) + ")");
    }
    return OkStatus();
  }
  Status Require(const YAML::Node& map, const std::string& parent, const char* k) const {
    if (!map[k]) return Fail(map, Join(parent, k), "missing");
    return OkStatus();
  }
  // Optional scalar map[k]: left at its default when absent.
  template <typename T>
  Status Get(const YAML::Node& map, const std::string& parent, const char* k, T* v) const {
    const YAML::Node n = map[k];
    if (!n) return OkStatus();
    T tmp{};
    if (!n.IsScalar() || !YAML::convert<T>::decode(n, tmp))
      return Fail(n, Join(parent, k), What(v));
    *v = tmp;
    return OkStatus();
  }
  template <typename T>
  Status Get(const YAML::Node& map, const std::string& parent, const char* k,
             std::optional<T>* v) const {
    if (!map[k]) return OkStatus();
    T tmp{};
    auto st = Get(map, parent, k, &tmp);
    if (st.ok()) *v = tmp;
    return st;
  }
  // One of names; *index = its position.
  Status Choice(const YAML::Node& map, const std::string& parent, const char* k,
                const std::vector<std::string>& names, const char* what, int* index) const {
    std::string s;
    if (!map[k]) return OkStatus();
    if (auto st = Get(map, parent, k, &s); !st.ok()) return st;
    const auto it = std::find(names.begin(), names.end(), s);
    if (it == names.end())
      return Fail(map[k], Join(parent, k),
                  std::string("unknown ") + what + " '" + s + "' (" + JoinNames(names) + ")");
    *index = static_cast<int>(it - names.begin());
    return OkStatus();
  }
  std::string Resolve(const std::string& p) const {
    if (p.empty() || fs::path(p).is_absolute()) return p;
    return (fs::path(path_).parent_path() / p).lexically_normal().string();
  }

  Status Top(DaemonOptions* o) const;
  Status Camera(const YAML::Node& n, const std::string& key, DaemonCameraOptions* c) const;
  Status Params(const YAML::Node& n, const std::string& key, int backend, BackendOptions* b) const;
  Status Sections(DaemonOptions* o) const;
  Status CrossCheck(DaemonOptions* o) const;

 private:
  static std::string Join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }
  static const char* What(const std::string*) { return "must be a string"; }
  static const char* What(const bool*) { return "must be true or false"; }
  static const char* What(const int*) { return "must be an integer"; }
  static const char* What(const int64_t*) { return "must be an integer"; }
  static const char* What(const double*) { return "must be a number"; }
  std::string path_;
  YAML::Node root_;
};

#define MCT_TRY(expr) \
  if (auto st_ = (expr); !st_.ok()) return st_.error()

Status DaemonYamlReader::Params(const YAML::Node& n, const std::string& key, int backend,
                                BackendOptions* b) const {
  static const std::vector<std::vector<std::string>> kKeys = {
      {"preset", "scene", "fps", "preload_frames", "seed"},
      {"path", "fps", "realtime", "loop"},
      {"device", "serial", "trigger", "exposure_us", "gain"},
      {"device", "format"},
      {"camera"}};
  const YAML::Node empty(YAML::NodeType::Map);
  const YAML::Node& p = n ? n : empty;
  MCT_TRY(Keys(p, key, kKeys[backend], std::string(" for backend '") + kBackends[backend] + "'"));
  if (backend == 0) {
    SimBackendOptions s;
    int64_t seed = 1;
    MCT_TRY(Get(p, key, "preset", &s.preset));
    MCT_TRY(Get(p, key, "scene", &s.scene_file));
    MCT_TRY(Get(p, key, "fps", &s.fps));
    MCT_TRY(Get(p, key, "preload_frames", &s.preload_frames));
    MCT_TRY(Get(p, key, "seed", &seed));
    if (seed < 0) return Fail(p["seed"], key + ".seed", "must be >= 0");
    s.seed = static_cast<uint64_t>(seed);
    s.scene_file = Resolve(s.scene_file);
    *b = s;
  } else if (backend == 1) {
    ReplayBackendOptions r;
    MCT_TRY(Get(p, key, "path", &r.path));
    MCT_TRY(Get(p, key, "fps", &r.fps));
    MCT_TRY(Get(p, key, "realtime", &r.realtime));
    MCT_TRY(Get(p, key, "loop", &r.loop));
    r.path = Resolve(r.path);
    *b = r;
  } else if (backend == 2) {
    AravisBackendOptions a;
    int trigger = 0;
    MCT_TRY(Get(p, key, "device", &a.device));
    MCT_TRY(Get(p, key, "serial", &a.serial));
    MCT_TRY(Choice(p, key, "trigger", {"software", "hardware"}, "trigger mode", &trigger));
    MCT_TRY(Get(p, key, "exposure_us", &a.exposure_us));
    MCT_TRY(Get(p, key, "gain", &a.gain_db));
    a.trigger = static_cast<TriggerMode>(trigger);
    *b = a;
  } else if (backend == 3) {
    V4l2BackendOptions v;
    MCT_TRY(Get(p, key, "device", &v.device));
    MCT_TRY(Get(p, key, "format", &v.format));
    *b = v;
  } else {
    LibcameraBackendOptions l;
    MCT_TRY(Get(p, key, "camera", &l.camera));
    *b = l;
  }
  return OkStatus();
}

Status DaemonYamlReader::Camera(const YAML::Node& n, const std::string& key,
                                DaemonCameraOptions* c) const {
  MCT_TRY(Keys(n, key, {"id", "backend", "params", "pool_frames", "cpu", "rt_priority"}));
  MCT_TRY(Require(n, key, "id"));
  MCT_TRY(Require(n, key, "backend"));
  MCT_TRY(Get(n, key, "id", &c->id));
  int backend = 0;
  MCT_TRY(
      Choice(n, key, "backend", {std::begin(kBackends), std::end(kBackends)}, "backend", &backend));
  MCT_TRY(Params(n["params"], key + ".params", backend, &c->backend));
  MCT_TRY(Get(n, key, "pool_frames", &c->pool_frames));
  MCT_TRY(Get(n, key, "cpu", &c->cpu));
  return Get(n, key, "rt_priority", &c->rt_priority);
}

Status DaemonYamlReader::Sections(DaemonOptions* o) const {
  const YAML::Node& r = root_;
  if (r["lcm"]) {
    const YAML::Node l = r["lcm"];
    MCT_TRY(Keys(l, "lcm",
                 {"url", "pose_channel_prefix", "detections_channel_prefix", "status_channel",
                  "publish_detections"}));
    MCT_TRY(Get(l, "lcm", "url", &o->lcm.url));
    MCT_TRY(Get(l, "lcm", "pose_channel_prefix", &o->lcm.pose_channel_prefix));
    MCT_TRY(Get(l, "lcm", "detections_channel_prefix", &o->lcm.detections_channel_prefix));
    MCT_TRY(Get(l, "lcm", "status_channel", &o->lcm.status_channel));
    MCT_TRY(Get(l, "lcm", "publish_detections", &o->lcm.publish_detections));
  }
  if (r["detector"]) {
    const YAML::Node d = r["detector"];
    MCT_TRY(Keys(d, "detector",
                 {"dictionary", "refinement", "inverted", "roi_search", "full_frame_every_n",
                  "full_frame_search", "refine_tracked"}));
    MCT_TRY(Get(d, "detector", "dictionary", &o->detector.markers.dictionary));
    int refine = 0;
    MCT_TRY(Choice(d, "detector", "refinement", {"edge-lines", "subpix", "contour", "none"},
                   "corner refinement", &refine));
    if (d["refinement"]) o->detector.markers.refinement = static_cast<CornerRefinement>(refine);
    MCT_TRY(Get(d, "detector", "inverted", &o->detector.markers.detect_inverted));
    MCT_TRY(Get(d, "detector", "roi_search", &o->detector.roi_search));
    MCT_TRY(Get(d, "detector", "full_frame_every_n", &o->detector.full_frame_every_n));
    MCT_TRY(Get(d, "detector", "refine_tracked", &o->detector.refine_tracked));
    int where = o->detector.background_full_frame ? 0 : 1;
    MCT_TRY(Choice(d, "detector", "full_frame_search", {"background", "inline"},
                   "full-frame search", &where));
    o->detector.background_full_frame = where == 0;
  }
  if (r["tracker"]) {
    const YAML::Node t = r["tracker"];
    MCT_TRY(Keys(t, "tracker", {"loss", "loss_px", "outlier_px", "lost_after_frames"}));
    int loss = static_cast<int>(o->tracker.loss);
    MCT_TRY(Choice(t, "tracker", "loss", {"none", "huber", "cauchy"}, "robust loss", &loss));
    o->tracker.loss = static_cast<DaemonLoss>(loss);
    MCT_TRY(Get(t, "tracker", "loss_px", &o->tracker.loss_px));
    MCT_TRY(Get(t, "tracker", "outlier_px", &o->tracker.outlier_px));
    MCT_TRY(Get(t, "tracker", "lost_after_frames", &o->tracker.lost_after_frames));
  }
  if (r["frame_sets"]) {
    const YAML::Node f = r["frame_sets"];
    MCT_TRY(Keys(f, "frame_sets", {"tolerance_fraction", "deadline_ms"}));
    MCT_TRY(Get(f, "frame_sets", "tolerance_fraction", &o->frame_sets.tolerance_fraction));
    MCT_TRY(Get(f, "frame_sets", "deadline_ms", &o->frame_sets.deadline_ms));
  }
  if (r["watchdog"]) {
    MCT_TRY(Keys(r["watchdog"], "watchdog", {"stall_ms"}));
    MCT_TRY(Get(r["watchdog"], "watchdog", "stall_ms", &o->watchdog_stall_ms));
  }
  MCT_TRY(Get(r, "", "threads", &o->threads));
  int level = static_cast<int>(o->log_level);
  MCT_TRY(
      Choice(r, "", "log_level", {"trace", "debug", "info", "warn", "error"}, "log level", &level));
  o->log_level = static_cast<LogLevel>(level);
  return OkStatus();
}

Status DaemonYamlReader::Top(DaemonOptions* o) const {
  const YAML::Node& r = root_;
  if (!r.IsMap()) return MakeError(path_ + ": not a mctrackd config (expected a mapping)");
  MCT_TRY(Keys(r, "",
               {"calibration", "lcm", "cameras", "objects", "detector", "tracker", "frame_sets",
                "threads", "log_level", "watchdog"}));
  MCT_TRY(Require(r, "", "calibration"));
  MCT_TRY(Require(r, "", "cameras"));
  MCT_TRY(Get(r, "", "calibration", &o->calibration_path));
  o->calibration_path = Resolve(o->calibration_path);
  const YAML::Node cams = r["cameras"];
  if (!cams.IsSequence() || cams.size() == 0)
    return Fail(cams, "cameras", "must be a non-empty list");
  for (size_t i = 0; i < cams.size(); ++i) {
    o->cameras.emplace_back();
    MCT_TRY(Camera(cams[i], "cameras[" + std::to_string(i) + "]", &o->cameras.back()));
  }
  if (const YAML::Node objs = r["objects"]) {
    if (!objs.IsSequence()) return Fail(objs, "objects", "must be a list of object ids");
    for (size_t i = 0; i < objs.size(); ++i) {
      std::string id;
      if (!objs[i].IsScalar() || !YAML::convert<std::string>::decode(objs[i], id))
        return Fail(objs[i], "objects[" + std::to_string(i) + "]", "must be an object id");
      o->objects.push_back(id);
    }
  }
  MCT_TRY(Sections(o));
  if (std::string why; !o->Check(&why)) return FailCheck(why);
  return CrossCheck(o);
}

Status DaemonYamlReader::CrossCheck(DaemonOptions* o) const {
  const YAML::Node& r = root_;
  auto cal = ReadCalibration(o->calibration_path);
  if (!cal.ok()) return Fail(r["calibration"], "calibration", cal.error().message);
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
  }
  if (c.objects.empty())
    return Fail(r["calibration"], "calibration",
                "'" + o->calibration_path + "' has no objects to track");
  for (size_t i = 0; i < o->objects.size(); ++i)
    if (std::find(obj_ids.begin(), obj_ids.end(), o->objects[i]) == obj_ids.end())
      return FailCheck("objects[" + std::to_string(i) + "]: object '" + o->objects[i] +
                       "' is not in the calibration (" + JoinNames(obj_ids) + ")");
  if (o->objects.empty()) o->objects = obj_ids;
  // A marker id on two objects would make every detection of it ambiguous.
  const int dict_size =
      GetDictionary(*DictionaryIdFromName(o->detector.markers.dictionary))->bytesList.rows;
  std::map<int, std::string> owner;
  for (const auto& ob : c.objects) {
    for (const auto& m : ob.markers) {
      auto [it, fresh] = owner.emplace(m.id, ob.id);
      if (!fresh)
        return Fail(r["calibration"], "calibration",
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

Result<DaemonOptions> ReadDaemonConfig(const std::string& path) {
  YAML::Node root;
  if (auto st = config_internal::LoadYamlFile(path, &root); !st.ok()) return st.error();
  DaemonOptions o;
  o.config_path = path;
  try {
    if (auto st = DaemonYamlReader(path, root).Top(&o); !st.ok()) return st.error();
  } catch (const YAML::Exception& e) {
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  return o;
}

}  // namespace mct
