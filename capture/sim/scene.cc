// Scene maths: the smooth trajectory and the ground-truth calibration in the conventions every
// estimator uses (rig frame = camera 0, object frame = its smallest-id marker).
#include "capture/sim/scene.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace mct::sim {
namespace {

// Transform from the scene's object frame to the frame of its reference marker (the GT object
// frame): object_from_gtobject = object_from_marker[reference].
Rigid3d ObjectFromReferenceMarker(const RigidObject& object) {
  assert(!object.markers.empty());
  int ref = object.markers.front().id;
  for (const auto& m : object.markers) ref = std::min(ref, m.id);
  return object.Find(ref)->object_from_marker;
}

}  // namespace

Rigid3d Trajectory::RigFromObject(double t_s) const {
  const double two_pi = 2.0 * M_PI;
  Eigen::Vector3d p = center, aa;
  for (int k = 0; k < 3; ++k) {
    p[k] += amplitude[k] * std::sin(two_pi * frequency[k] * t_s + phase[k]);
    aa[k] = rot_amplitude[k] * std::sin(two_pi * rot_frequency[k] * t_s + rot_phase[k]);
  }
  const Rigid3d wobble = Rigid3d::FromAngleAxis(aa, p);
  const Rigid3d spin(
      Eigen::Quaterniond(Eigen::AngleAxisd(spin_rate * t_s, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d::Zero());
  const Rigid3d world_from_object =
      wobble * Rigid3d(base.normalized(), Eigen::Vector3d::Zero()) * spin;
  return rig_from_world * world_from_object;
}

bool RenderOptions::Check(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (supersample < 1 || supersample > 16) return fail("supersample must be in 1..16");
  if (!(blur_sigma_px >= 0.0 && blur_sigma_px <= 10.0))
    return fail("blur_sigma_px must be in [0, 10]");
  if (!(noise_sigma >= 0.0 && noise_sigma <= 100.0)) return fail("noise_sigma must be in [0, 100]");
  if (black < 0 || black > 255 || white < 0 || white > 255 || black >= white)
    return fail("need 0 <= black < white <= 255");
  if (!(margin >= 0.0 && margin <= 2.0)) return fail("margin must be in [0, 2]");
  if (background_texture != 0 && background_texture != 1)
    return fail("background_texture must be 0 or 1");
  if (!(defocus_radius_px >= 0.0 && defocus_radius_px <= 10.0))
    return fail("defocus_radius_px must be in [0, 10]");
  if (!(motion_blur_px >= 0.0 && motion_blur_px <= 20.0))
    return fail("motion_blur_px must be in [0, 20]");
  if (!(std::abs(motion_blur_deg) <= 360.0)) return fail("motion_blur_deg must be in [-360, 360]");
  if (!(gamma >= 0.2 && gamma <= 5.0)) return fail("gamma must be in [0.2, 5]");
  if (!(shoulder >= 0.0 && shoulder <= 0.5)) return fail("shoulder must be in [0, 0.5]");
  if (!(vignetting >= 0.0 && vignetting <= 0.8)) return fail("vignetting must be in [0, 0.8]");
  if (jpeg_quality < 0 || jpeg_quality > 100) return fail("jpeg_quality must be in 0..100");
  if (!(sharpen >= 0.0 && sharpen <= 3.0)) return fail("sharpen must be in [0, 3]");
  return true;
}

Calibration Scene::GroundTruthCalibration() const {
  assert(!cameras.empty());
  Calibration calib;
  calib.reference_camera = cameras[0].camera.id;
  const Rigid3d camera0_from_rig = cameras[0].rig_from_camera.Inverse();
  for (const auto& c : cameras) {
    CalibratedCamera out = c;
    out.rig_from_camera = camera0_from_rig * c.rig_from_camera;
    calib.cameras.push_back(out);
  }
  calib.cameras[0].rig_from_camera = Rigid3d();  // exactly, not up to rounding
  for (const auto& so : objects) {
    RigidObject obj = so.object;
    std::sort(obj.markers.begin(), obj.markers.end(),
              [](const MarkerPlacement& a, const MarkerPlacement& b) { return a.id < b.id; });
    obj.reference_marker = obj.markers.front().id;
    const Rigid3d marker0_from_object = ObjectFromReferenceMarker(so.object).Inverse();
    for (auto& m : obj.markers) m.object_from_marker = marker0_from_object * m.object_from_marker;
    obj.markers.front().object_from_marker = Rigid3d();
    calib.objects.push_back(obj);
  }
  return calib;
}

Rigid3d Scene::GroundTruthRigFromObject(int object_index, int frame) const {
  return GroundTruthRigFromObjectAt(object_index, FrameTimeS(frame));
}

std::vector<TrajectoryRow> Scene::GroundTruthTrajectory(int object_index) const {
  std::vector<TrajectoryRow> rows(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    rows[f].frame = f;
    rows[f].t_ns = FrameTimeNs(f);
    rows[f].object = objects[object_index].object.id;
    rows[f].rig_from_object = GroundTruthRigFromObject(object_index, f);
  }
  return rows;
}

Rigid3d Scene::GroundTruthRigFromObjectAt(int object_index, double t_s) const {
  assert(object_index >= 0 && object_index < static_cast<int>(objects.size()));
  const SimObject& so = objects[object_index];
  return cameras[0].rig_from_camera.Inverse() * so.trajectory.RigFromObject(t_s) *
         ObjectFromReferenceMarker(so.object);
}

int64_t Scene::FrameTimeNs(int frame) const {
  return static_cast<int64_t>(std::llround(static_cast<double>(frame) * 1e9 / fps));
}

}  // namespace mct::sim
