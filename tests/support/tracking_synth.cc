// World frame z up; cameras at (r cos a, r sin a, h) looking at the origin, OpenCV axes (y down).
// Object body: faces with outward normals +-x, +-y; marker frames z = normal, y = body z.
#include "tests/support/tracking_synth.h"

#include <cmath>

namespace mct::synth {
namespace {

Rigid3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x, R.col(1) = y, R.col(2) = z;
  return Rigid3d::FromMatrix(R, position);
}

Camera MakeCamera(const TrackingSynthOptions& o, int i) {
  Camera cam;
  cam.id = "cam" + std::to_string(i);
  cam.width = 640;
  cam.height = 480;
  cam.model = CameraModel::kPinholeRadTan;
  const double f = o.focal * (1.0 + 0.01 * i);
  cam.params = {f, f * 1.002, 320.0 + 2.0 * i, 240.0 - 1.5 * i, -0.12, 0.03, 0.001, -0.0008, 0.0};
  return cam;
}

// body_from_marker of marker `slot` (0..7) of one object.
Rigid3d BodyFromMarker(const TrackingSynthOptions& o, int slot) {
  if (o.top_grid) {
    const int row = slot / 4, col = slot % 4;
    const Eigen::Vector3d c(0.05 * (col - 1.5), 0.05 * (row - 0.5), o.face_offset);
    const Eigen::Quaterniond tilt(Eigen::AngleAxisd(0.15 * (col - 1.5), Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(0.2 * (row - 0.5), Eigen::Vector3d::UnitX()));
    return Rigid3d(tilt, c);
  }
  const Eigen::Vector3d normals[4] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                      -Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY()};
  const int face = slot / 2, up = slot % 2;
  const Eigen::Vector3d z = normals[face], y = Eigen::Vector3d::UnitZ(), x = y.cross(z);
  Eigen::Matrix3d R;
  R.col(0) = x, R.col(1) = y, R.col(2) = z;
  const Eigen::Vector3d c =
      o.face_offset * z + Eigen::Vector3d(0, 0, up ? 0.03 : -0.03) + x * (up ? 0.004 : -0.004);
  return Rigid3d::FromMatrix(R, c);
}

}  // namespace

TrackingRig MakeTrackingRig(const TrackingSynthOptions& o) {
  TrackingRig rig;
  rig.options = o;
  for (int i = 0; i < o.num_cameras; ++i) {
    const double a = 2.0 * M_PI * i / o.num_cameras + 0.1;
    rig.world_from_camera.push_back(
        LookAt(Eigen::Vector3d(o.radius * std::cos(a), o.radius * std::sin(a), o.height),
               Eigen::Vector3d(0.01 * i, -0.01 * i, 0.0)));
  }
  rig.rig_from_world = rig.world_from_camera[0].Inverse();
  rig.calibration.reference_camera = "cam0";
  for (int i = 0; i < o.num_cameras; ++i)
    rig.calibration.cameras.push_back(
        {MakeCamera(o, i), rig.rig_from_world * rig.world_from_camera[i]});
  for (int k = 0; k < o.num_objects; ++k) {
    RigidObject object;
    object.id = "object" + std::to_string(k);
    object.reference_marker = 10 * k;
    const Rigid3d ref_from_body = BodyFromMarker(o, 0).Inverse();
    for (int slot = 0; slot < 8; ++slot)
      object.markers.push_back(
          {10 * k + slot, o.marker_size, ref_from_body * BodyFromMarker(o, slot)});
    rig.calibration.objects.push_back(object);
  }
  return rig;
}

Rigid3d TruthPose(const TrackingRig& rig, int object, double t) {
  const double phase = 1.7 * object;
  const double spacing = 0.15 * (object - 0.5 * (rig.options.num_objects - 1));
  const Eigen::Vector3d p(spacing + 0.06 * std::sin(1.1 * t + phase),
                          0.05 * std::sin(0.7 * t + 1.0 + phase), 0.03 * std::sin(1.5 * t + 0.5));
  const double tilt = rig.options.top_grid ? 0.2 : 1.0;  // keep a top grid visible to all
  const Eigen::Quaterniond q =
      Eigen::AngleAxisd(0.9 * t + phase, Eigen::Vector3d::UnitZ()) *
      Eigen::AngleAxisd(tilt * 0.3 * std::sin(1.2 * t), Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(tilt * 0.25 * std::sin(0.8 * t + 0.4), Eigen::Vector3d::UnitY());
  const Rigid3d world_from_body(q, p);
  return rig.rig_from_world * world_from_body * BodyFromMarker(rig.options, 0);
}

PerCamera Render(const TrackingRig& rig, const std::vector<Rigid3d>& rig_from_object,
                 double noise_px, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, noise_px);
  const Calibration& calib = rig.calibration;
  PerCamera out(calib.cameras.size());
  for (size_t c = 0; c < calib.cameras.size(); ++c) {
    const Camera& cam = calib.cameras[c].camera;
    const Rigid3d camera_from_rig = calib.cameras[c].rig_from_camera.Inverse();
    for (size_t k = 0; k < rig_from_object.size(); ++k)
      for (const MarkerPlacement& m : calib.objects[k].markers) {
        const Rigid3d cfm = camera_from_rig * rig_from_object[k] * m.object_from_marker;
        const Eigen::Vector3d normal = cfm.rotation * Eigen::Vector3d::UnitZ();
        if (-normal.dot(cfm.translation.normalized()) < rig.options.min_facing_cos) continue;
        MarkerObservation obs;
        obs.id = m.id;
        bool inside = true;
        const auto corners = MarkerCorners(m.size);
        for (int l = 0; l < 4 && inside; ++l) {
          Eigen::Vector2d uv;
          inside = Project(cam, cfm * corners[l], &uv) && uv.x() > 2 && uv.y() > 2 &&
                   uv.x() < cam.width - 3 && uv.y() < cam.height - 3;
          obs.corners[l] = uv;
        }
        if (!inside) continue;
        if (noise_px > 0.0)
          for (auto& uv : obs.corners) uv += Eigen::Vector2d(noise(*rng), noise(*rng));
        out[c].push_back(obs);
      }
  }
  return out;
}

PerCamera Keep(const PerCamera& in, int camera, int marker_id) {
  PerCamera out(in.size());
  for (const MarkerObservation& obs : in[camera])
    if (marker_id < 0 || obs.id == marker_id) out[camera].push_back(obs);
  return out;
}

int CountDetections(const PerCamera& in) {
  int n = 0;
  for (const auto& c : in) n += static_cast<int>(c.size());
  return n;
}

}  // namespace mct::synth
