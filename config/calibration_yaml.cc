// calibration.yaml (format mctrack-calibration v1): strict reader (unknown keys are errors naming
// the key path) and an exact writer (shortest round-trip decimals, quaternions [w,x,y,z], w >= 0).
#include <algorithm>
#include <cmath>
#include <set>

#include <yaml-cpp/yaml.h>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/calibration_validate.h"
#include "config/format_util.h"

namespace mct {
namespace {

using config_internal::FormatDouble;

class YamlReader {
 public:
  explicit YamlReader(std::string path) : path_(std::move(path)) {}

  Error Fail(const YAML::Node& at, const std::string& key, const std::string& what) const {
    std::string loc = path_;
    if (at.IsDefined() && !at.Mark().is_null()) loc += ":" + std::to_string(at.Mark().line + 1);
    return MakeError(loc + ": key '" + key + "': " + what);
  }
  Status Map(const YAML::Node& n, const std::string& key, std::initializer_list<const char*> keys) {
    if (!n.IsMap()) return Fail(n, key, "must be a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.Scalar();
      if (std::none_of(keys.begin(), keys.end(), [&](const char* a) { return k == a; }))
        return Fail(kv.first, Join(key, k), "unknown key");
    }
    for (const char* k : keys)
      if (!Optional(k) && !n[k]) return Fail(n, Join(key, k), "missing");
    return OkStatus();
  }
  template <typename T>
  Status Get(const YAML::Node& n, const std::string& key, T* v, const char* what) const {
    if (!n.IsScalar() || !YAML::convert<T>::decode(n, *v)) return Fail(n, key, what);
    return OkStatus();
  }
  Status Numbers(const YAML::Node& n, const std::string& key, std::vector<double>* v) const {
    v->clear();
    if (!n.IsSequence()) return Fail(n, key, "must be a list of numbers");
    for (const auto& e : n) {
      double d = 0.0;
      if (!e.IsScalar() || !YAML::convert<double>::decode(e, d))
        return Fail(e, key,
                    "'" + (e.IsScalar() ? e.Scalar() : std::string("?")) + "' is not a number");
      v->push_back(d);
    }
    return OkStatus();
  }
  Status Pose(const YAML::Node& n, const std::string& key, Rigid3d* pose) {
    if (auto st = Map(n, key, {"q", "t"}); !st.ok()) return st;
    std::vector<double> q, t;
    if (auto st = Numbers(n["q"], key + ".q", &q); !st.ok()) return st;
    if (auto st = Numbers(n["t"], key + ".t", &t); !st.ok()) return st;
    auto r = config_internal::RigidFromFields(q, t);
    if (!r.ok()) return Fail(n, key, r.error().message);
    *pose = *r;
    return OkStatus();
  }
  Status Camera(const YAML::Node& n, const std::string& key, CalibratedCamera* out);
  Status Object(const YAML::Node& n, const std::string& key, RigidObject* out);
  Status Top(const YAML::Node& root, Calibration* cal);

 private:
  static std::string Join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }
  static bool Optional(const char* key) { return std::string(key) == "objects"; }
  std::string path_;
};

Status YamlReader::Camera(const YAML::Node& n, const std::string& key, CalibratedCamera* out) {
  auto st = Map(n, key, {"id", "width", "height", "model", "K", "dist", "rig_from_camera"});
  if (!st.ok()) return st;
  std::string id, model;
  int64_t w = 0, h = 0;
  std::vector<double> K, dist;
  if (!(st = Get(n["id"], key + ".id", &id, "must be a string")).ok()) return st;
  if (!(st = Get(n["width"], key + ".width", &w, "must be an integer")).ok()) return st;
  if (!(st = Get(n["height"], key + ".height", &h, "must be an integer")).ok()) return st;
  if (!(st = Get(n["model"], key + ".model", &model, "must be a string")).ok()) return st;
  if (!(st = Numbers(n["K"], key + ".K", &K)).ok()) return st;
  if (!(st = Numbers(n["dist"], key + ".dist", &dist)).ok()) return st;
  auto cam = config_internal::CameraFromFields(id, w, h, model, K, dist);
  if (!cam.ok()) return Fail(n, key, cam.error().message);
  out->camera = *cam;
  return Pose(n["rig_from_camera"], key + ".rig_from_camera", &out->rig_from_camera);
}

Status YamlReader::Object(const YAML::Node& n, const std::string& key, RigidObject* out) {
  auto st = Map(n, key, {"id", "reference_marker", "markers"});
  if (!st.ok()) return st;
  if (!(st = Get(n["id"], key + ".id", &out->id, "must be a string")).ok()) return st;
  if (!(st = Get(n["reference_marker"], key + ".reference_marker", &out->reference_marker,
                 "must be an integer marker id"))
           .ok())
    return st;
  const YAML::Node ms = n["markers"];
  if (!ms.IsSequence()) return Fail(ms, key + ".markers", "must be a list");
  for (size_t i = 0; i < ms.size(); ++i) {
    const std::string mk = key + ".markers[" + std::to_string(i) + "]";
    if (!(st = Map(ms[i], mk, {"id", "size", "object_from_marker"})).ok()) return st;
    MarkerPlacement m;
    if (!(st = Get(ms[i]["id"], mk + ".id", &m.id, "must be an integer")).ok()) return st;
    if (!(st = Get(ms[i]["size"], mk + ".size", &m.size, "must be a number (m)")).ok()) return st;
    if (!(st = Pose(ms[i]["object_from_marker"], mk + ".object_from_marker", &m.object_from_marker))
             .ok())
      return st;
    out->markers.push_back(m);
  }
  return OkStatus();
}

Status YamlReader::Top(const YAML::Node& root, Calibration* cal) {
  if (!root.IsMap()) return MakeError(path_ + ": not a calibration file (expected a mapping)");
  auto st = Map(root, "", {"format", "version", "reference_camera", "cameras", "objects"});
  if (!st.ok()) return st;
  std::string format;
  int version = 0;
  if (!Get(root["format"], "format", &format, "").ok() || format != "mctrack-calibration")
    return Fail(root["format"], "format", "must be mctrack-calibration");
  if (!Get(root["version"], "version", &version, "").ok() || version != 1)
    return Fail(root["version"], "version",
                "unsupported version '" + root["version"].Scalar() + "', this reader supports 1");
  st =
      Get(root["reference_camera"], "reference_camera", &cal->reference_camera, "must be a string");
  if (!st.ok()) return st;
  const YAML::Node cams = root["cameras"];
  if (!cams.IsSequence() || cams.size() == 0)
    return Fail(cams, "cameras", "must be a non-empty list");
  for (size_t i = 0; i < cams.size(); ++i) {
    cal->cameras.emplace_back();
    st = Camera(cams[i], "cameras[" + std::to_string(i) + "]", &cal->cameras.back());
    if (!st.ok()) return st;
  }
  const YAML::Node objs = root["objects"];
  if (objs && !objs.IsNull()) {
    if (!objs.IsSequence()) return Fail(objs, "objects", "must be a list");
    for (size_t i = 0; i < objs.size(); ++i) {
      cal->objects.emplace_back();
      st = Object(objs[i], "objects[" + std::to_string(i) + "]", &cal->objects.back());
      if (!st.ok()) return st;
    }
  }
  if (std::string why = config_internal::ValidateCalibration(*cal); !why.empty())
    return MakeError(path_ + ": " + why);
  for (auto& o : cal->objects)
    std::sort(o.markers.begin(), o.markers.end(),
              [](const MarkerPlacement& a, const MarkerPlacement& b) { return a.id < b.id; });
  return OkStatus();
}

// Plain scalar when unambiguous, else a double-quoted YAML string.
std::string YamlString(const std::string& s) {
  static const std::set<std::string> kReserved = {"true", "false", "yes", "no", "on",  "off",
                                                  "null", "y",     "n",   "~",  "nan", "inf"};
  bool plain = !s.empty() && (std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_');
  for (char c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.')
      plain = false;
  std::string lower = s;
  std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
  if (plain && !kReserved.count(lower)) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    if (c == '\n') {
      q += "\\n";
      continue;
    }
    q += c;
  }
  return q + "\"";
}

std::string List(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + FormatDouble(v[i]);
  return s + "]";
}

std::string Pose(const Rigid3d& p) {
  const Eigen::Quaterniond q = config_internal::FileQuaternion(p.rotation);
  return "{q: " + List({q.w(), q.x(), q.y(), q.z()}) +
         ", t: " + List({p.translation.x(), p.translation.y(), p.translation.z()}) + "}";
}

}  // namespace

Result<Calibration> ReadCalibration(const std::string& path) {
  YAML::Node root;
  if (auto st = config_internal::LoadYamlFile(path, &root); !st.ok()) return st.error();
  Calibration cal;
  try {
    if (auto st = YamlReader(path).Top(root, &cal); !st.ok()) return st.error();
  } catch (const YAML::Exception& e) {  // e.g. a scalar where a mapping is expected
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  return cal;
}

std::string CalibrationToYaml(const Calibration& cal) {
  std::string s = "format: mctrack-calibration\nversion: 1\n";
  s += "reference_camera: " + YamlString(cal.reference_camera) + "\ncameras:\n";
  for (const auto& c : cal.cameras) {
    s += "  - id: " + YamlString(c.camera.id) + "\n";
    s += "    width: " + std::to_string(c.camera.width) + "\n";
    s += "    height: " + std::to_string(c.camera.height) + "\n";
    s += "    model: " + std::string(CameraModelName(c.camera.model)) + "\n";
    s += "    K: " + List(config_internal::CameraK(c.camera)) + "\n";
    s += "    dist: " + List(config_internal::CameraDist(c.camera)) + "\n";
    s += "    rig_from_camera: " + Pose(c.rig_from_camera) + "\n";
  }
  s += cal.objects.empty() ? "objects: []\n" : "objects:\n";
  for (const auto& o : cal.objects) {
    s += "  - id: " + YamlString(o.id) + "\n";
    s += "    reference_marker: " + std::to_string(o.reference_marker) + "\n    markers:\n";
    for (const auto& m : o.markers) {
      s += "      - id: " + std::to_string(m.id) + "\n";
      s += "        size: " + FormatDouble(m.size) + "\n";
      s += "        object_from_marker: " + Pose(m.object_from_marker) + "\n";
    }
  }
  return s;
}

Status WriteCalibration(const std::string& path, const Calibration& calibration) {
  if (std::string why = config_internal::ValidateCalibration(calibration); !why.empty())
    return MakeError("cannot write '" + path + "': " + why);
  return WriteFileAtomic(path, CalibrationToYaml(calibration));
}

}  // namespace mct
