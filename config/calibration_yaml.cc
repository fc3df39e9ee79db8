// calibration.yaml (format mctrack-calibration v1): strict reader (unknown keys are errors naming
// the key path) and an exact writer (shortest round-trip decimals, quaternions [w,x,y,z], w >= 0).
#include <algorithm>
#include <cmath>
#include <set>

#include <yaml-cpp/yaml.h>

#include "binder/binder.h"
#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/calibration_validate.h"
#include "config/format_util.h"

namespace mct {
namespace {

using config_internal::FormatDouble;

using bind::Binder;
using bind::Range;

// The calibration.yaml table. Value checks that need several fields (camera model and its
// coefficient count, unit quaternions, reference camera and marker) are in CameraFromFields,
// RigidFromFields and ValidateCalibration; their messages are placed at the owning key.
class YamlReader {
 public:
  explicit YamlReader(const Binder& b) : b_(b) {}

  Status Pose(const YAML::Node& n, const std::string& key, Rigid3d* pose) const {
    std::vector<double> q, t;
    auto st = b_.Map(
        n, key, {Binder::Required(Numbers("q", 4, &q)), Binder::Required(Numbers("t", 3, &t))});
    if (!st.ok()) return st;
    auto r = config_internal::RigidFromFields(q, t);
    if (!r.ok()) return b_.Fail(n, key, r.error().message);
    *pose = *r;
    return OkStatus();
  }
  Status Camera(const YAML::Node& n, const std::string& key, CalibratedCamera* out) const;
  Status Object(const YAML::Node& n, const std::string& key, RigidObject* out) const;
  Status Top(Calibration* cal) const;

 private:
  // A list of numbers; its length is checked with the other fields (CameraFromFields).
  bind::Field Numbers(const char* key, size_t max, std::vector<double>* v) const {
    return b_.Custom(key, [this, max, v](const YAML::Node& n, const std::string& k) {
      return b_.Numbers(n, k, 0, std::max<size_t>(max, 16), v);
    });
  }
  bind::Field PoseField(const char* key, Rigid3d* pose) const {
    return Binder::Required(b_.Custom(
        key, [this, pose](const YAML::Node& n, const std::string& k) { return Pose(n, k, pose); }));
  }
  const Binder& b_;
};

Status YamlReader::Camera(const YAML::Node& n, const std::string& key,
                          CalibratedCamera* out) const {
  std::string id, model;
  int64_t w = 0, h = 0;
  std::vector<double> K, dist;
  auto st =
      b_.Map(n, key,
             {Binder::Required(b_.String("id", &id)),
              Binder::Required(b_.Integer("width", &w, 1, 1000000)),
              Binder::Required(b_.Integer("height", &h, 1, 1000000)),
              Binder::Required(b_.String("model", &model)), Binder::Required(Numbers("K", 4, &K)),
              Binder::Required(Numbers("dist", 8, &dist)),
              b_.Number("response_gamma", &out->response_gamma, Range::Closed(0.2, 5.0)),
              b_.Custom("rig_from_camera",
                        [](const YAML::Node&, const std::string&) { return OkStatus(); })});
  if (!st.ok()) return st;
  auto cam = config_internal::CameraFromFields(id, w, h, model, K, dist);
  if (!cam.ok()) return b_.Fail(n, key, cam.error().message);
  out->camera = *cam;
  if (!n["rig_from_camera"]) return b_.Fail(n, key + ".rig_from_camera", "missing");
  return Pose(n["rig_from_camera"], key + ".rig_from_camera", &out->rig_from_camera);
}

Status YamlReader::Object(const YAML::Node& n, const std::string& key, RigidObject* out) const {
  auto marker = [&](const YAML::Node& m, const std::string& mk, size_t) -> Status {
    MarkerPlacement p;
    auto st = b_.Map(m, mk,
                     {Binder::Required(b_.Integer("id", &p.id, 0, 1000000)),
                      Binder::Required(b_.Number("size", &p.size, {}, "m")),
                      PoseField("object_from_marker", &p.object_from_marker)});
    if (st.ok()) out->markers.push_back(p);
    return st;
  };
  return b_.Map(
      n, key,
      {Binder::Required(b_.String("id", &out->id)),
       Binder::Required(b_.Integer("reference_marker", &out->reference_marker, 0, 1000000,
                                   "an integer marker id")),
       Binder::Required(b_.Custom("markers", [&](const YAML::Node& ms, const std::string& k) {
         return b_.List(ms, k, 0, marker);
       }))});
}

Status YamlReader::Top(Calibration* cal) const {
  const YAML::Node& root = b_.root();
  if (!root.IsMap()) return b_.Fail(root, "", "not a calibration file (expected a mapping)");
  std::string format, rig_frame = "reference_camera";
  int64_t version = 0;
  auto st = b_.Map(
      root, "",
      {Binder::Required(b_.String("format", &format)),
       Binder::Required(b_.Integer("version", &version)),
       Binder::Required(b_.String("reference_camera", &cal->reference_camera)),
       b_.String("rig_frame", &rig_frame),
       Binder::Required(b_.Custom("cameras",
                                  [&](const YAML::Node& n, const std::string& k) {
                                    return b_.List(
                                        n, k, 1,
                                        [&](const YAML::Node& c, const std::string& ck, size_t) {
                                          cal->cameras.emplace_back();
                                          return Camera(c, ck, &cal->cameras.back());
                                        });
                                  })),
       b_.Custom("objects", [&](const YAML::Node& n, const std::string& k) -> Status {
         if (n.IsNull()) return OkStatus();
         return b_.List(n, k, 0, [&](const YAML::Node& o, const std::string& ok, size_t) {
           cal->objects.emplace_back();
           return Object(o, ok, &cal->objects.back());
         });
       })});
  if (!st.ok()) return st;
  if (format != "mctrack-calibration")
    return b_.Fail(root["format"], "format", "must be mctrack-calibration");
  if (rig_frame != "reference_camera" && rig_frame != "kept")
    return b_.Fail(root["rig_frame"], "rig_frame", "must be reference_camera or kept");
  cal->rig_frame_kept = rig_frame == "kept";
  if (version != 1)
    return b_.Fail(
        root["version"], "version",
        "unsupported version '" + root["version"].Scalar() + "', this reader supports 1");
  if (std::string why = config_internal::ValidateCalibration(*cal); !why.empty())
    return b_.FailPath(why);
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

Result<Calibration> FromBinder(const std::string& path, const Result<Binder>& b) {
  if (!b.ok()) return b.error();
  Calibration cal;
  try {
    if (auto st = YamlReader(*b).Top(&cal); !st.ok()) return st.error();
  } catch (const YAML::Exception& e) {  // e.g. a scalar where a mapping is expected
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  return cal;
}

}  // namespace

Result<Calibration> ReadCalibration(const std::string& path) {
  return FromBinder(path, Binder::Load(path));
}

Result<Calibration> ParseCalibration(const std::string& path, const std::string& text) {
  return FromBinder(path, Binder::Parse(path, text));
}

std::string CalibrationToYaml(const Calibration& cal) {
  std::string s = "format: mctrack-calibration\nversion: 1\n";
  s += "reference_camera: " + YamlString(cal.reference_camera) + "\n";
  if (cal.rig_frame_kept) s += "rig_frame: kept\n";
  s += "cameras:\n";
  for (const auto& c : cal.cameras) {
    s += "  - id: " + YamlString(c.camera.id) + "\n";
    s += "    width: " + std::to_string(c.camera.width) + "\n";
    s += "    height: " + std::to_string(c.camera.height) + "\n";
    s += "    model: " + std::string(CameraModelName(c.camera.model)) + "\n";
    s += "    K: " + List(config_internal::CameraK(c.camera)) + "\n";
    s += "    dist: " + List(config_internal::CameraDist(c.camera)) + "\n";
    s += "    rig_from_camera: " + Pose(c.rig_from_camera) + "\n";
    if (c.response_gamma != 1.0)
      s += "    response_gamma: " + FormatDouble(c.response_gamma) + "\n";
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
