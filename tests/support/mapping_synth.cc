// World frame z up; cameras at (r cos a, r sin a, h) looking at the origin, OpenCV axes (y down).
// Object body: faces with outward normals +-x, +-y; marker frames z = normal, y = body z.
#include "tests/support/mapping_synth.h"

#include <cmath>
#include <map>
#include <random>

#include "core/geometry/horn.h"

namespace mct::synth {
namespace {

Rigid3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x, R.col(1) = y, R.col(2) = z;
  return Rigid3d::FromMatrix(R, position);  // world_from_camera
}

Camera MakeCamera(const MappingSynthOptions& o, int i) {
  Camera cam;
  cam.id = "cam" + std::to_string(i);
  cam.width = 640;
  cam.height = 480;
  cam.model = o.model;
  const double f = o.focal * (1.0 + 0.01 * i);
  if (o.model == CameraModel::kPinholeRadTan)
    cam.params = {f, f * 1.002, 320.0 + 2.0 * i, 240.0 - 1.5 * i, -0.12, 0.03, 0.001, -0.0008, 0.0};
  else
    cam.params = {f, f, 321.0 - i, 239.0 + i, -0.015, 0.004, -0.002, 0.0003, 0.0};
  return cam;
}

// Object k > 0: beside object 0 (0.2 m apart on a line through the centre), its own
// frequencies and phases, spinning the other way for odd k.
Rigid3d WorldFromObject(int frame, int num_frames, int k = 0) {
  const double u = static_cast<double>(frame) / std::max(1, num_frames - 1);
  const double t = 6.0 * u + 1.7 * k;
  const double f = 1.0 + 0.23 * k;
  const Eigen::Vector3d offset =
      k == 0 ? Eigen::Vector3d::Zero()
             : Eigen::Vector3d(0.2 * ((k + 1) / 2) * (k % 2 ? 1 : -1), 0.05 * k, 0.0);
  const Eigen::Vector3d p =
      offset + Eigen::Vector3d(0.08 * std::sin(2.1 * f * t), 0.07 * std::sin(1.3 * f * t + 1.0),
                               0.04 * std::sin(2.9 * f * t + 0.5));
  const double spin = k % 2 ? -1.0 : 1.0;
  const Eigen::Quaterniond q =
      Eigen::AngleAxisd(spin * 2.0 * 2.0 * M_PI * u + k, Eigen::Vector3d::UnitZ()) *
      Eigen::AngleAxisd(0.35 * std::sin(2.3 * t), Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(0.3 * std::sin(1.7 * t + 0.4), Eigen::Vector3d::UnitY());
  return Rigid3d(q, p);
}

}  // namespace

MappingSynth MakeMappingSynth(const MappingSynthOptions& o) {
  MappingSynth s;
  s.session.dictionary = "DICT_4X4_50";
  s.session.marker_size = o.marker_size;
  std::vector<Rigid3d> world_from_camera;
  for (int i = 0; i < o.num_cameras; ++i) {
    const double a = 2.0 * M_PI * i / o.num_cameras + 0.1;
    world_from_camera.push_back(
        LookAt(Eigen::Vector3d(o.radius * std::cos(a), o.radius * std::sin(a), o.height),
               Eigen::Vector3d(0.01 * i, -0.01 * i, 0.0)));
    s.session.cameras.push_back(MakeCamera(o, i));
  }
  const Rigid3d rig_from_world = world_from_camera[0].Inverse();
  s.truth.reference_camera = s.session.cameras[0].id;
  for (int i = 0; i < o.num_cameras; ++i)
    s.truth.cameras.push_back({s.session.cameras[i], rig_from_world * world_from_camera[i]});

  for (int k = 0; k < std::max(1, o.num_objects); ++k) {
    RigidObject object;
    object.id = k == 0 ? "object" : "tool" + std::to_string(k);
    object.reference_marker = 10 * k;
    const Eigen::Vector3d normals[4] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                        -Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY()};
    for (int face = 0; face < 4; ++face)
      for (int slot = 0; slot < 2; ++slot) {
        const Eigen::Vector3d z = normals[face], y = Eigen::Vector3d::UnitZ(), x = y.cross(z);
        Eigen::Matrix3d R;
        R.col(0) = x, R.col(1) = y, R.col(2) = z;
        const Eigen::Vector3d c = o.face_offset * z + Eigen::Vector3d(0, 0, slot ? 0.03 : -0.03) +
                                  x * (slot ? 0.004 : -0.004);
        object.markers.push_back(
            {10 * k + 2 * face + slot, o.marker_size, Rigid3d::FromMatrix(R, c)});
      }
    s.truth.objects.push_back(object);
  }
  s.rig_from_objects.resize(s.truth.objects.size());

  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> noise(0.0, o.noise_px);
  const auto corners = MarkerCorners(o.marker_size);
  for (int f = 0; f < o.num_frames; ++f) {
    std::vector<Rigid3d> world_from_objects;
    for (size_t k = 0; k < s.truth.objects.size(); ++k) {
      world_from_objects.push_back(WorldFromObject(f, o.num_frames, static_cast<int>(k)));
      s.rig_from_objects[k].push_back(rig_from_world * world_from_objects.back());
    }
    s.rig_from_object.push_back(s.rig_from_objects[0].back());
    FrameSet fs;
    fs.frame = f;
    fs.t_ns = static_cast<int64_t>(f) * 33'333'333;
    fs.cameras.resize(o.num_cameras);
    for (int c = 0; c < o.num_cameras; ++c) {
      const Camera& cam = s.session.cameras[c];
      for (size_t k = 0; k < s.truth.objects.size(); ++k)
        for (const auto& m : s.truth.objects[k].markers) {
          const Rigid3d& world_from_object = world_from_objects[k];
          Rigid3d object_from_marker = m.object_from_marker;
          if (m.id == o.spinning_marker) {
            const double a = o.spin_deg * M_PI / 180.0 * std::sin(f / 7.0);
            object_from_marker.rotation =
                object_from_marker.rotation * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ());
          }
          const Rigid3d cfm =
              world_from_camera[c].Inverse() * world_from_object * object_from_marker;
          const Eigen::Vector3d normal = cfm.rotation * Eigen::Vector3d::UnitZ();
          if (-normal.dot(cfm.translation.normalized()) < o.min_facing_cos) continue;
          MarkerObservation obs;
          obs.id = m.id;
          bool inside = true;
          for (int l = 0; l < 4 && inside; ++l) {
            Eigen::Vector2d uv;
            inside = Project(cam, cfm * corners[l], &uv) && uv.x() > 2 && uv.y() > 2 &&
                     uv.x() < cam.width - 3 && uv.y() < cam.height - 3;
            obs.corners[l] = uv;
          }
          if (!inside) continue;
          for (auto& uv : obs.corners) uv += Eigen::Vector2d(noise(rng), noise(rng));
          fs.cameras[c].push_back(obs);
          ++s.detections;
        }
    }
    s.session.frames.push_back(fs);
  }
  return s;
}

MappingErrors CompareObjectWithTruth(const MappingSynth& synth, const MapperResult& result,
                                     int object_index) {
  MappingSynth one;
  one.truth.cameras = synth.truth.cameras;
  one.truth.objects = {synth.truth.objects.at(object_index)};
  one.rig_from_object = synth.rig_from_objects.at(object_index);
  MapperResult sub;
  sub.calibration.cameras = result.calibration.cameras;
  for (const auto& obj : result.calibration.objects)
    if (obj.id == one.truth.objects[0].id) sub.calibration.objects.push_back(obj);
  for (const auto& row : result.trajectory)
    if (row.object == one.truth.objects[0].id) sub.trajectory.push_back(row);
  if (sub.calibration.objects.empty()) return MappingErrors{1e9, 1e9, 1e9, 1e9, 1e9, 0};
  return CompareWithTruth(one, sub);
}

MappingErrors CompareWithTruth(const MappingSynth& synth, const MapperResult& result) {
  MappingErrors e;
  std::vector<Eigen::Vector3d> a, b;
  for (const auto& cc : result.calibration.cameras) {
    const int i = synth.truth.CameraIndex(cc.camera.id);
    a.push_back(cc.rig_from_camera.translation);
    b.push_back(synth.truth.cameras[i].rig_from_camera.translation);
  }
  if (auto al = AlignPoints(a, b))
    for (size_t i = 0; i < a.size(); ++i)
      e.camera_max_m = std::max(e.camera_max_m, (al->b_from_a * a[i] - b[i]).norm());

  const RigidObject& est = result.calibration.objects.at(0);
  const RigidObject& gt = synth.truth.objects.at(0);
  a.clear(), b.clear();
  for (const auto& m : est.markers) {
    const MarkerPlacement* g = gt.Find(m.id);
    if (!g) continue;  // not on the object (a false detection mapped anyway)
    for (const auto& c : MarkerCorners(m.size)) {
      a.push_back(m.object_from_marker * c);
      b.push_back(g->object_from_marker * c);
    }
  }
  if (auto al = AlignPoints(a, b))
    for (size_t i = 0; i < a.size(); ++i)
      e.marker_max_m = std::max(e.marker_max_m, (al->b_from_a * a[i] - b[i]).norm());

  // Estimated object frame = reference marker frame: compare with truth * object_from_ref.
  const Rigid3d body_from_ref = gt.Find(est.reference_marker)->object_from_marker;
  for (const auto& row : result.trajectory) {
    const Rigid3d truth = synth.rig_from_object[row.frame] * body_from_ref;
    const double deg = RotationAngleBetween(truth, row.rig_from_object) * 180.0 / M_PI;
    e.pose_mean_m += (truth.translation - row.rig_from_object.translation).norm();
    e.pose_mean_deg += deg;
    e.pose_max_deg = std::max(e.pose_max_deg, deg);
    ++e.frames_compared;
  }
  if (e.frames_compared > 0) {
    e.pose_mean_m /= e.frames_compared;
    e.pose_mean_deg /= e.frames_compared;
  }
  return e;
}

}  // namespace mct::synth
