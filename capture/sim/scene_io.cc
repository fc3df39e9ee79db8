// Scene files (YAML). Every key is checked: unknown keys, wrong types and bad values are errors
// that name the file and the key path, e.g. "scene.yaml: cameras[2].K: expected 4 numbers".
// Quaternions are [w, x, y, z]; doubles are written with 17 digits so files round-trip exactly.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>

#include <yaml-cpp/yaml.h>

#include "binder/binder.h"
#include "capture/sim/scene.h"
#include "core/markers/dictionary.h"

namespace mct::sim {
namespace {

using bind::Binder;
using bind::Field;
using bind::Range;

#define MCT_TRY(expr) \
  if (auto st_ = (expr); !st_.ok()) return st_

// The scene file's tables. Every field is bound by a Binder; what needs several fields (camera
// model and coefficients, marker ids against the dictionary) is checked after its table.
class SceneReader {
 public:
  explicit SceneReader(const Binder& b) : b_(b) {}
  Status Scene(sim::Scene* s) const;

 private:
  Field Vec3(const char* key, Eigen::Vector3d* v) const {
    return b_.Custom(key, [this, v](const YAML::Node& n, const std::string& k) -> Status {
      std::vector<double> x;
      MCT_TRY(b_.Numbers(n, k, 3, 3, &x));
      *v = Eigen::Vector3d(x[0], x[1], x[2]);
      return OkStatus();
    });
  }
  Field Quat(const char* key, Eigen::Quaterniond* q) const {
    return b_.Custom(key, [this, q](const YAML::Node& n, const std::string& k) -> Status {
      std::vector<double> x;
      MCT_TRY(b_.Numbers(n, k, 4, 4, &x));
      Eigen::Quaterniond r(x[0], x[1], x[2], x[3]);
      const double norm = r.norm();
      if (std::abs(norm - 1.0) > 1e-3)
        return b_.Fail(n, k, "expected a unit quaternion [w, x, y, z]");
      if (std::abs(norm - 1.0) > 1e-15) r.normalize();
      *q = r;
      return OkStatus();
    });
  }
  Field Rigid(const char* key, Rigid3d* r) const {
    return b_.Custom(key, [this, r](const YAML::Node& n, const std::string& k) {
      return b_.Map(n, k,
                    {Binder::Required(Quat("q", &r->rotation)),
                     Binder::Required(Vec3("t", &r->translation))});
    });
  }
  Status Render(const YAML::Node& n, const std::string& key, RenderOptions* o) const;
  Status Camera(const YAML::Node& n, const std::string& key, CalibratedCamera* c) const;
  Status Trajectory(const YAML::Node& n, const std::string& key, sim::Trajectory* t) const;
  Status Object(const YAML::Node& n, const std::string& key, int dict_size, SimObject* so) const;
  const Binder& b_;
};

Status SceneReader::Render(const YAML::Node& n, const std::string& key, RenderOptions* o) const {
  MCT_TRY(
      b_.Map(n, key,
             {b_.Integer("supersample", &o->supersample, 1, 16),
              b_.Number("blur_sigma_px", &o->blur_sigma_px, Range::Closed(0, 10), "px"),
              b_.Number("noise_sigma", &o->noise_sigma, Range::Closed(0, 100), "grey levels"),
              b_.Integer("black", &o->black, 0, 255), b_.Integer("white", &o->white, 0, 255),
              b_.Number("margin", &o->margin, Range::Closed(0, 2), "of the marker side"),
              b_.Integer("background_texture", &o->background_texture, 0, 1),
              b_.Number("defocus_radius_px", &o->defocus_radius_px, Range::Closed(0, 10), "px"),
              b_.Number("motion_blur_px", &o->motion_blur_px, Range::Closed(0, 20), "px"),
              b_.Number("motion_blur_deg", &o->motion_blur_deg, Range::Closed(-360, 360), "deg"),
              b_.Number("gamma", &o->gamma, Range::Closed(0.2, 5)),
              b_.Number("shoulder", &o->shoulder, Range::Closed(0, 0.5), "of the range"),
              b_.Number("vignetting", &o->vignetting, Range::Closed(0, 0.8)),
              b_.Boolean("bayer", &o->bayer), b_.Integer("jpeg_quality", &o->jpeg_quality, 0, 100),
              b_.Number("sharpen", &o->sharpen, Range::Closed(0, 3))}));
  std::string why;
  if (!o->Check(&why)) return b_.Fail(n, key, why);
  return OkStatus();
}

Status SceneReader::Camera(const YAML::Node& n, const std::string& key, CalibratedCamera* c) const {
  std::string model;
  std::vector<double> K, d;
  const Status st = b_.Map(
      n, key,
      {Binder::Required(b_.String("id", &c->camera.id)),
       Binder::Required(b_.Integer("width", &c->camera.width)),
       Binder::Required(b_.Integer("height", &c->camera.height)),
       Binder::Required(b_.Custom("model",
                                  [&](const YAML::Node& v, const std::string& k) -> Status {
                                    MCT_TRY(b_.GetString(v, k, &model));
                                    const auto m = CameraModelFromName(model);
                                    if (!m)
                                      return b_.Fail(v, k,
                                                     "unknown model '" + model +
                                                         "' (expected pinhole-radtan or "
                                                         "fisheye-equidistant)");
                                    c->camera.model = *m;
                                    return OkStatus();
                                  })),
       Binder::Required(b_.Custom(
           "K",
           [&](const YAML::Node& v, const std::string& k) { return b_.Numbers(v, k, 4, 4, &K); })),
       Binder::Required(b_.Custom("dist",
                                  [&](const YAML::Node& v, const std::string& k) {
                                    const size_t nd = NumDistortionParams(c->camera.model);
                                    const size_t lo =
                                        c->camera.model == CameraModel::kPinholeRadTan ? 4 : nd;
                                    return b_.Numbers(v, k, lo, nd, &d);
                                  })),
       Binder::Required(Rigid("rig_from_camera", &c->rig_from_camera))});
  if (!st.ok()) return st;
  for (int i = 0; i < 4; ++i) c->camera.params[i] = K[i];
  for (size_t i = 0; i < d.size(); ++i) c->camera.params[4 + i] = d[i];
  std::string why;
  if (!c->camera.Check(&why)) return b_.Fail(n, key, why);
  return OkStatus();
}

Status SceneReader::Trajectory(const YAML::Node& n, const std::string& key,
                               sim::Trajectory* t) const {
  return b_.Map(
      n, key,
      {Vec3("center", &t->center), Vec3("amplitude", &t->amplitude),
       Vec3("frequency", &t->frequency), Vec3("phase", &t->phase),
       Vec3("rot_amplitude", &t->rot_amplitude), Vec3("rot_frequency", &t->rot_frequency),
       Vec3("rot_phase", &t->rot_phase), b_.Number("spin_rate", &t->spin_rate, {}, "rad/s"),
       Quat("base", &t->base), Rigid("rig_from_world", &t->rig_from_world)});
}

Status SceneReader::Object(const YAML::Node& n, const std::string& key, int dict_size,
                           SimObject* so) const {
  std::set<int> ids;
  std::optional<int> reference;
  auto marker = [&](const YAML::Node& m, const std::string& mk, size_t) -> Status {
    MarkerPlacement mp;
    MCT_TRY(b_.Map(m, mk,
                   {Binder::Required(b_.Integer("id", &mp.id, 0, dict_size - 1, "a marker id")),
                    Binder::Required(b_.Number("size", &mp.size, Range::Open(0, 10), "m")),
                    Binder::Required(Rigid("object_from_marker", &mp.object_from_marker))}));
    if (!ids.insert(mp.id).second)
      return b_.Fail(m["id"], mk + ".id", "duplicate marker id " + std::to_string(mp.id));
    so->object.markers.push_back(mp);
    return OkStatus();
  };
  const Status st = b_.Map(
      n, key,
      {Binder::Required(b_.String("id", &so->object.id)),
       b_.Integer("reference_marker", &reference, 0, dict_size - 1, "a marker id"),
       Binder::Required(b_.Custom(
           "markers",
           [&](const YAML::Node& ms, const std::string& k) { return b_.List(ms, k, 1, marker); })),
       b_.Custom("trajectory", [&](const YAML::Node& v, const std::string& k) {
         return Trajectory(v, k, &so->trajectory);
       })});
  if (!st.ok()) return st;
  std::sort(so->object.markers.begin(), so->object.markers.end(),
            [](const MarkerPlacement& a, const MarkerPlacement& b) { return a.id < b.id; });
  so->object.reference_marker = reference.value_or(*ids.begin());
  if (!ids.count(so->object.reference_marker))
    return b_.Fail(n["reference_marker"], key + ".reference_marker",
                   "not one of the object's marker ids");
  return OkStatus();
}

Status SceneReader::Scene(sim::Scene* s) const {
  int dict_size = 0;
  std::set<std::string> cam_ids, obj_ids;
  auto dictionary = [&](const YAML::Node& v, const std::string& k) -> Status {
    MCT_TRY(b_.GetString(v, k, &s->dictionary));
    if (!DictionaryIdFromName(s->dictionary))
      return b_.Fail(v, k, "unknown dictionary '" + s->dictionary + "'");
    return OkStatus();
  };
  auto camera = [&](const YAML::Node& c, const std::string& ck, size_t) -> Status {
    s->cameras.emplace_back();
    MCT_TRY(Camera(c, ck, &s->cameras.back()));
    if (!cam_ids.insert(s->cameras.back().camera.id).second)
      return b_.Fail(c["id"], ck + ".id", "duplicate camera id");
    return OkStatus();
  };
  auto object = [&](const YAML::Node& o, const std::string& ok, size_t) -> Status {
    s->objects.emplace_back();
    MCT_TRY(Object(o, ok, dict_size, &s->objects.back()));
    if (!obj_ids.insert(s->objects.back().object.id).second)
      return b_.Fail(o["id"], ok + ".id", "duplicate object id");
    return OkStatus();
  };
  const YAML::Node& root = b_.root();
  if (root["dictionary"]) MCT_TRY(dictionary(root["dictionary"], "dictionary"));
  dict_size = GetDictionary(*DictionaryIdFromName(s->dictionary))->bytesList.rows;
  return b_.Map(
      root, "",
      {b_.String("name", &s->name), b_.Custom("dictionary", dictionary),
       b_.Integer("num_frames", &s->num_frames, 1),
       b_.Number("fps", &s->fps, Range::AboveUpTo(0, 10000), "Hz"), b_.Integer("seed", &s->seed),
       b_.Custom("render", [&](const YAML::Node& v,
                               const std::string& k) { return Render(v, k, &s->render); }),
       Binder::Required(b_.Custom(
           "cameras",
           [&](const YAML::Node& v, const std::string& k) { return b_.List(v, k, 1, camera); })),
       Binder::Required(b_.Custom("objects", [&](const YAML::Node& v, const std::string& k) {
         return b_.List(v, k, 0, object);
       }))});
}

#undef MCT_TRY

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
  e << YAML::Key << "background_texture" << YAML::Value << r.background_texture;
  e << YAML::Key << "defocus_radius_px" << YAML::Value << r.defocus_radius_px;
  e << YAML::Key << "motion_blur_px" << YAML::Value << r.motion_blur_px;
  e << YAML::Key << "motion_blur_deg" << YAML::Value << r.motion_blur_deg;
  e << YAML::Key << "gamma" << YAML::Value << r.gamma;
  e << YAML::Key << "shoulder" << YAML::Value << r.shoulder;
  e << YAML::Key << "vignetting" << YAML::Value << r.vignetting;
  e << YAML::Key << "bayer" << YAML::Value << r.bayer;
  e << YAML::Key << "jpeg_quality" << YAML::Value << r.jpeg_quality;
  e << YAML::Key << "sharpen" << YAML::Value << r.sharpen << YAML::EndMap;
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
  auto b = Binder::Load(path);
  if (!b.ok()) return b.error();
  if (!b->root().IsMap()) return b->Fail(b->root(), "", "not a scene file (expected a mapping)");
  Scene s;
  if (auto st = SceneReader(*b).Scene(&s); !st.ok()) return st.error();
  return s;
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
