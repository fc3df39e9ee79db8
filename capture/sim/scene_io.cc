// Scene files (YAML). Every key is checked: unknown keys, wrong types and bad values are errors
// that name the file and the key path, e.g. "scene.yaml: cameras[2].K: expected 4 numbers".
// Quaternions are [w, x, y, z]; doubles are written with 17 digits so files round-trip exactly.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include <yaml-cpp/yaml.h>

#include "capture/sim/scene.h"
#include "core/markers/dictionary.h"

namespace mct::sim {
namespace {

struct ParseError {
  std::string key, what;
};

[[noreturn]] void Fail(const std::string& key, const std::string& what) {
  throw ParseError{key, what};
}

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

void CheckKeys(const YAML::Node& map, const std::string& path, std::set<std::string> allowed) {
  if (!map.IsMap()) Fail(path.empty() ? "(top level)" : path, "expected a mapping");
  for (const auto& kv : map) {
    const std::string k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      Fail(Join(path, k), "unknown key (allowed: " + list + ")");
    }
  }
}

YAML::Node Require(const YAML::Node& map, const std::string& path, const std::string& key) {
  const YAML::Node n = map[key];
  if (!n) Fail(Join(path, key), "missing");
  return n;
}

template <typename T>
T Scalar(const YAML::Node& n, const std::string& key, const char* type) {
  if (!n.IsScalar()) Fail(key, std::string("expected ") + type);
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    Fail(key, std::string("expected ") + type + ", got '" + n.Scalar() + "'");
  }
}

double Number(const YAML::Node& n, const std::string& key) {
  const double v = Scalar<double>(n, key, "a number");
  if (!std::isfinite(v)) Fail(key, "expected a finite number");
  return v;
}

std::vector<double> Numbers(const YAML::Node& n, const std::string& key, size_t lo, size_t hi) {
  const std::string count =
      lo == hi ? std::to_string(lo) : std::to_string(lo) + "-" + std::to_string(hi);
  if (!n.IsSequence() || n.size() < lo || n.size() > hi)
    Fail(key, "expected " + count + " numbers");
  std::vector<double> v;
  for (size_t i = 0; i < n.size(); ++i)
    v.push_back(Number(n[i], key + "[" + std::to_string(i) + "]"));
  return v;
}

Eigen::Vector3d Vec3(const YAML::Node& n, const std::string& key) {
  const auto v = Numbers(n, key, 3, 3);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

Eigen::Quaterniond Quat(const YAML::Node& n, const std::string& key) {
  const auto v = Numbers(n, key, 4, 4);
  Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > 1e-3) Fail(key, "expected a unit quaternion [w, x, y, z]");
  if (std::abs(norm - 1.0) > 1e-15) q.normalize();
  return q;
}

Rigid3d ParseRigid(const YAML::Node& n, const std::string& key) {
  CheckKeys(n, key, {"q", "t"});
  return Rigid3d(Quat(Require(n, key, "q"), key + ".q"), Vec3(Require(n, key, "t"), key + ".t"));
}

RenderOptions ParseRender(const YAML::Node& n, const std::string& key) {
  CheckKeys(n, key,
            {"supersample", "blur_sigma_px", "noise_sigma", "black", "white", "margin",
             "background_texture"});
  RenderOptions o;
  auto get_int = [&](const char* k, int* out) {
    if (n[k]) *out = Scalar<int>(n[k], Join(key, k), "an integer");
  };
  auto get_num = [&](const char* k, double* out) {
    if (n[k]) *out = Number(n[k], Join(key, k));
  };
  get_int("supersample", &o.supersample);
  get_num("blur_sigma_px", &o.blur_sigma_px);
  get_num("noise_sigma", &o.noise_sigma);
  get_int("black", &o.black);
  get_int("white", &o.white);
  get_num("margin", &o.margin);
  get_int("background_texture", &o.background_texture);
  std::string why;
  if (!o.Check(&why)) Fail(key, why);
  return o;
}

CalibratedCamera ParseCamera(const YAML::Node& n, const std::string& key) {
  CheckKeys(n, key, {"id", "width", "height", "model", "K", "dist", "rig_from_camera"});
  CalibratedCamera c;
  c.camera.id = Scalar<std::string>(Require(n, key, "id"), key + ".id", "a string");
  c.camera.width = Scalar<int>(Require(n, key, "width"), key + ".width", "an integer");
  c.camera.height = Scalar<int>(Require(n, key, "height"), key + ".height", "an integer");
  const std::string model =
      Scalar<std::string>(Require(n, key, "model"), key + ".model", "a string");
  const auto m = CameraModelFromName(model);
  if (!m)
    Fail(key + ".model",
         "unknown model '" + model + "' (expected pinhole-radtan or fisheye-equidistant)");
  c.camera.model = *m;
  const auto K = Numbers(Require(n, key, "K"), key + ".K", 4, 4);
  const size_t nd = NumDistortionParams(*m);
  const auto d = Numbers(Require(n, key, "dist"), key + ".dist",
                         *m == CameraModel::kPinholeRadTan ? 4 : nd, nd);
  for (int i = 0; i < 4; ++i) c.camera.params[i] = K[i];
  for (size_t i = 0; i < d.size(); ++i) c.camera.params[4 + i] = d[i];
  std::string why;
  if (!c.camera.Check(&why)) Fail(key, why);
  c.rig_from_camera = ParseRigid(Require(n, key, "rig_from_camera"), key + ".rig_from_camera");
  return c;
}

Trajectory ParseTrajectory(const YAML::Node& n, const std::string& key) {
  CheckKeys(n, key,
            {"center", "amplitude", "frequency", "phase", "rot_amplitude", "rot_frequency",
             "rot_phase", "spin_rate", "base", "rig_from_world"});
  Trajectory t;
  const std::pair<const char*, Eigen::Vector3d*> vecs[] = {{"center", &t.center},
                                                           {"amplitude", &t.amplitude},
                                                           {"frequency", &t.frequency},
                                                           {"phase", &t.phase},
                                                           {"rot_amplitude", &t.rot_amplitude},
                                                           {"rot_frequency", &t.rot_frequency},
                                                           {"rot_phase", &t.rot_phase}};
  for (const auto& [k, v] : vecs)
    if (n[k]) *v = Vec3(n[k], Join(key, k));
  if (n["spin_rate"]) t.spin_rate = Number(n["spin_rate"], Join(key, "spin_rate"));
  if (n["base"]) t.base = Quat(n["base"], Join(key, "base"));
  if (n["rig_from_world"])
    t.rig_from_world = ParseRigid(n["rig_from_world"], Join(key, "rig_from_world"));
  return t;
}

SimObject ParseObject(const YAML::Node& n, const std::string& key, int dict_size) {
  CheckKeys(n, key, {"id", "reference_marker", "markers", "trajectory"});
  SimObject so;
  so.object.id = Scalar<std::string>(Require(n, key, "id"), key + ".id", "a string");
  const YAML::Node ms = Require(n, key, "markers");
  if (!ms.IsSequence() || ms.size() == 0) Fail(key + ".markers", "expected a non-empty list");
  std::set<int> ids;
  for (size_t i = 0; i < ms.size(); ++i) {
    const std::string mk = key + ".markers[" + std::to_string(i) + "]";
    CheckKeys(ms[i], mk, {"id", "size", "object_from_marker"});
    MarkerPlacement mp;
    mp.id = Scalar<int>(Require(ms[i], mk, "id"), mk + ".id", "an integer");
    if (mp.id < 0 || mp.id >= dict_size)
      Fail(mk + ".id", "marker id must be in 0.." + std::to_string(dict_size - 1));
    if (!ids.insert(mp.id).second) Fail(mk + ".id", "duplicate marker id " + std::to_string(mp.id));
    mp.size = Number(Require(ms[i], mk, "size"), mk + ".size");
    if (!(mp.size > 0.0 && mp.size < 10.0))
      Fail(mk + ".size", "expected a side length in m (0, 10)");
    mp.object_from_marker =
        ParseRigid(Require(ms[i], mk, "object_from_marker"), mk + ".object_from_marker");
    so.object.markers.push_back(mp);
  }
  std::sort(so.object.markers.begin(), so.object.markers.end(),
            [](const MarkerPlacement& a, const MarkerPlacement& b) { return a.id < b.id; });
  so.object.reference_marker = *ids.begin();
  if (n["reference_marker"]) {
    so.object.reference_marker =
        Scalar<int>(n["reference_marker"], key + ".reference_marker", "an integer");
    if (!ids.count(so.object.reference_marker))
      Fail(key + ".reference_marker", "not one of the object's marker ids");
  }
  if (n["trajectory"]) so.trajectory = ParseTrajectory(n["trajectory"], key + ".trajectory");
  return so;
}

Scene ParseScene(const YAML::Node& root) {
  CheckKeys(root, "",
            {"name", "dictionary", "num_frames", "fps", "seed", "render", "cameras", "objects"});
  Scene s;
  if (root["name"]) s.name = Scalar<std::string>(root["name"], "name", "a string");
  if (root["dictionary"])
    s.dictionary = Scalar<std::string>(root["dictionary"], "dictionary", "a string");
  const auto dict_id = DictionaryIdFromName(s.dictionary);
  if (!dict_id) Fail("dictionary", "unknown dictionary '" + s.dictionary + "'");
  const int dict_size = GetDictionary(*dict_id)->bytesList.rows;
  if (root["num_frames"])
    s.num_frames = Scalar<int>(root["num_frames"], "num_frames", "an integer");
  if (s.num_frames < 1) Fail("num_frames", "must be >= 1");
  if (root["fps"]) s.fps = Number(root["fps"], "fps");
  if (!(s.fps > 0.0)) Fail("fps", "must be > 0");
  if (root["seed"]) s.seed = Scalar<uint64_t>(root["seed"], "seed", "a non-negative integer");
  if (root["render"]) s.render = ParseRender(root["render"], "render");
  const YAML::Node cams = Require(root, "", "cameras");
  if (!cams.IsSequence() || cams.size() == 0) Fail("cameras", "expected a non-empty list");
  std::set<std::string> cam_ids;
  for (size_t i = 0; i < cams.size(); ++i) {
    const std::string ck = "cameras[" + std::to_string(i) + "]";
    s.cameras.push_back(ParseCamera(cams[i], ck));
    if (!cam_ids.insert(s.cameras.back().camera.id).second) Fail(ck + ".id", "duplicate camera id");
  }
  const YAML::Node objs = Require(root, "", "objects");
  if (!objs.IsSequence()) Fail("objects", "expected a list");
  std::set<std::string> obj_ids;
  for (size_t i = 0; i < objs.size(); ++i) {
    const std::string ok = "objects[" + std::to_string(i) + "]";
    s.objects.push_back(ParseObject(objs[i], ok, dict_size));
    if (!obj_ids.insert(s.objects.back().object.id).second) Fail(ok + ".id", "duplicate object id");
  }
  return s;
}

void EmitVec(YAML::Emitter& e, const double* v, int n) {
  e << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < n; ++i) e << v[i];
  e << YAML::EndSeq;
}

void EmitRigid(YAML::Emitter& e, const Rigid3d& r) {
  const Eigen::Quaterniond& q = r.rotation;
  const double qv[4] = {q.w(), q.x(), q.y(), q.z()};
  e << YAML::Flow << YAML::BeginMap << YAML::Key << "q" << YAML::Value;
  EmitVec(e, qv, 4);
  e << YAML::Key << "t" << YAML::Value;
  EmitVec(e, r.translation.data(), 3);
  e << YAML::EndMap;
}

void EmitTrajectory(YAML::Emitter& e, const Trajectory& t) {
  e << YAML::BeginMap;
  const std::pair<const char*, const Eigen::Vector3d*> vecs[] = {
      {"center", &t.center},
      {"amplitude", &t.amplitude},
      {"frequency", &t.frequency},
      {"phase", &t.phase},
      {"rot_amplitude", &t.rot_amplitude},
      {"rot_frequency", &t.rot_frequency},
      {"rot_phase", &t.rot_phase}};
  for (const auto& [k, v] : vecs) {
    e << YAML::Key << k << YAML::Value;
    EmitVec(e, v->data(), 3);
  }
  e << YAML::Key << "spin_rate" << YAML::Value << t.spin_rate;
  const double b[4] = {t.base.w(), t.base.x(), t.base.y(), t.base.z()};
  e << YAML::Key << "base" << YAML::Value;
  EmitVec(e, b, 4);
  e << YAML::Key << "rig_from_world" << YAML::Value;
  EmitRigid(e, t.rig_from_world);
  e << YAML::EndMap;
}

std::string EmitScene(const Scene& s) {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << YAML::BeginMap;
  e << YAML::Key << "name" << YAML::Value << s.name;
  e << YAML::Key << "dictionary" << YAML::Value << s.dictionary;
  e << YAML::Key << "num_frames" << YAML::Value << s.num_frames;
  e << YAML::Key << "fps" << YAML::Value << s.fps;
  e << YAML::Key << "seed" << YAML::Value << s.seed;
  const RenderOptions& r = s.render;
  e << YAML::Key << "render" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "supersample" << YAML::Value << r.supersample;
  e << YAML::Key << "blur_sigma_px" << YAML::Value << r.blur_sigma_px;
  e << YAML::Key << "noise_sigma" << YAML::Value << r.noise_sigma;
  e << YAML::Key << "black" << YAML::Value << r.black;
  e << YAML::Key << "white" << YAML::Value << r.white;
  e << YAML::Key << "margin" << YAML::Value << r.margin;
  e << YAML::Key << "background_texture" << YAML::Value << r.background_texture << YAML::EndMap;
  e << YAML::Key << "cameras" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : s.cameras) {
    e << YAML::BeginMap;
    e << YAML::Key << "id" << YAML::Value << c.camera.id;
    e << YAML::Key << "width" << YAML::Value << c.camera.width;
    e << YAML::Key << "height" << YAML::Value << c.camera.height;
    e << YAML::Key << "model" << YAML::Value << std::string(CameraModelName(c.camera.model));
    e << YAML::Key << "K" << YAML::Value;
    EmitVec(e, c.camera.params.data(), 4);
    e << YAML::Key << "dist" << YAML::Value;
    EmitVec(e, c.camera.params.data() + 4, NumDistortionParams(c.camera.model));
    e << YAML::Key << "rig_from_camera" << YAML::Value;
    EmitRigid(e, c.rig_from_camera);
    e << YAML::EndMap;
  }
  e << YAML::EndSeq << YAML::Key << "objects" << YAML::Value << YAML::BeginSeq;
  for (const auto& o : s.objects) {
    e << YAML::BeginMap << YAML::Key << "id" << YAML::Value << o.object.id;
    e << YAML::Key << "reference_marker" << YAML::Value << o.object.reference_marker;
    e << YAML::Key << "markers" << YAML::Value << YAML::BeginSeq;
    for (const auto& m : o.object.markers) {
      e << YAML::Flow << YAML::BeginMap << YAML::Key << "id" << YAML::Value << m.id;
      e << YAML::Key << "size" << YAML::Value << m.size;
      e << YAML::Key << "object_from_marker" << YAML::Value;
      EmitRigid(e, m.object_from_marker);
      e << YAML::EndMap;
    }
    e << YAML::EndSeq << YAML::Key << "trajectory" << YAML::Value;
    EmitTrajectory(e, o.trajectory);
    e << YAML::EndMap;
  }
  e << YAML::EndSeq << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace

Result<Scene> ReadScene(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return MakeError(path + ": cannot open the file");
  } catch (const YAML::ParserException& e) {
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) +
                     ": YAML syntax error: " + e.msg);
  }
  try {
    return ParseScene(root);
  } catch (const ParseError& e) {
    return MakeError(path + ": " + e.key + ": " + e.what);
  } catch (const YAML::Exception& e) {
    return MakeError(path + ": " + e.msg);
  }
}

Status WriteScene(const std::string& path, const Scene& scene) {
  const std::string content = EmitScene(scene);
  // Temp file + rename so readers never see half a file.
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return MakeError(path + ": cannot create " + tmp);
  const bool written = std::fwrite(content.data(), 1, content.size(), f) == content.size() &&
                       std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
  if (std::fclose(f) != 0 || !written) {
    std::remove(tmp.c_str());
    return MakeError(path + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    return MakeError(path + ": cannot rename " + tmp + ": " + ec.message());
  }
  return OkStatus();
}

}  // namespace mct::sim
