// Rig alignment from camera centres (Horn), object alignment from marker corners, then per-frame
// object pose errors expressed in the truth's rig frame.
#include "core/evaluation/evaluation.h"
#include "core/base/median.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/geometry/horn.h"

namespace mct {
namespace {

double Mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / v.size();
}

constexpr double kRadToDeg = 180.0 / M_PI;

}  // namespace

Result<AccuracySummary> EvaluateAccuracy(const Calibration& estimate,
                                         const std::vector<TrajectoryRow>& estimate_trajectory,
                                         const Calibration& truth,
                                         const std::vector<TrajectoryRow>& truth_trajectory) {
  AccuracySummary s;
  // Rig: align estimated camera centres to the true ones.
  std::vector<Eigen::Vector3d> ce, ct;
  std::vector<std::pair<const CalibratedCamera*, const CalibratedCamera*>> cam_pairs;
  for (const auto& c : truth.cameras) {
    const int i = estimate.CameraIndex(c.camera.id);
    if (i < 0) continue;
    ce.push_back(estimate.cameras[i].rig_from_camera.translation);
    ct.push_back(c.rig_from_camera.translation);
    cam_pairs.emplace_back(&estimate.cameras[i], &c);
  }
  const auto rig = AlignPoints(ce, ct);
  if (!rig) return MakeError("fewer than 3 non-collinear cameras match the ground truth");
  const Rigid3d truth_from_est = rig->b_from_a;
  s.cameras = static_cast<int>(ce.size());
  s.camera_translation_mm = rig->mean_error * 1e3;
  std::vector<double> cam_rot;
  for (const auto& [e, t] : cam_pairs)
    cam_rot.push_back(
        RotationAngleBetween(truth_from_est * e->rig_from_camera, t->rig_from_camera));
  s.camera_rotation_deg = Mean(cam_rot) * kRadToDeg;

  // Object: align marker corners of the estimate's object frame to the truth's.
  if (estimate.objects.empty() || truth.objects.empty()) return MakeError("no object to compare");
  const RigidObject& oe = estimate.objects[0];
  // The truth object sharing most marker ids (a truth of several objects; the first on a tie).
  size_t best = 0;
  int best_shared = -1;
  for (size_t k = 0; k < truth.objects.size(); ++k) {
    int shared = 0;
    for (const auto& m : truth.objects[k].markers) shared += oe.Find(m.id) != nullptr;
    if (shared > best_shared) best = k, best_shared = shared;
  }
  const RigidObject& ot = truth.objects[best];
  std::vector<Eigen::Vector3d> me, mt;
  for (const auto& m : ot.markers) {
    const MarkerPlacement* e = oe.Find(m.id);
    if (!e) continue;
    for (const auto& c : MarkerCorners(m.size)) {
      me.push_back(e->object_from_marker * c);
      mt.push_back(m.object_from_marker * c);
    }
    ++s.markers;
  }
  const auto obj = AlignPoints(me, mt);
  if (!obj || s.markers < 2) return MakeError("fewer than 2 markers match the ground truth");
  s.configuration_mm = obj->mean_error * 1e3;
  const auto sim = AlignPoints(me, mt, /*with_scale=*/true);
  s.scale_error = sim ? std::abs(sim->scale - 1.0) : 0.0;
  const Rigid3d truthobj_from_estobj = obj->b_from_a;

  // Trajectory: rig_from_object mapped into the truth's rig and object frames.
  std::map<int64_t, const TrajectoryRow*> truth_rows;
  for (const auto& r : truth_trajectory)
    if (r.object == ot.id || truth_trajectory.size() == 0) truth_rows[r.frame] = &r;
  std::vector<std::pair<const Rigid3d*, const Rigid3d*>> matched;  // (estimate, truth)
  for (const auto& r : estimate_trajectory) {
    auto it = truth_rows.find(r.frame);
    if (it != truth_rows.end())
      matched.emplace_back(&r.rig_from_object, &it->second->rig_from_object);
  }
  std::vector<Eigen::Vector3d> pe, pt;
  for (const auto& [e, t] : matched) {
    pe.push_back((*e * truthobj_from_estobj.Inverse()).translation);
    pt.push_back(t->translation);
  }
  const auto traj = AlignPoints(pe, pt);
  const Rigid3d truth_from_est_traj = traj ? traj->b_from_a : truth_from_est;
  std::vector<double> et, er, dt, dr;
  for (const auto& [e, t] : matched) {
    const Rigid3d est = truth_from_est_traj * *e * truthobj_from_estobj.Inverse();
    et.push_back((est.translation - t->translation).norm() * 1e3);
    er.push_back(RotationAngleBetween(est, *t) * kRadToDeg);
    const Rigid3d direct = *e * truthobj_from_estobj.Inverse();
    dt.push_back((direct.translation - t->translation).norm() * 1e3);
    dr.push_back(RotationAngleBetween(direct, *t) * kRadToDeg);
  }
  s.frames = static_cast<int>(et.size());
  if (s.frames == 0) return MakeError("no trajectory frame matches the ground truth");
  s.object_translation_mm = Mean(et);
  s.object_rotation_deg = Mean(er);
  s.object_translation_median_mm = Median(et);
  s.object_rotation_median_deg = Median(er);
  s.object_rotation_max_deg = *std::max_element(er.begin(), er.end());
  s.object_rotation_over_1deg =
      static_cast<int>(std::count_if(er.begin(), er.end(), [](double d) { return d > 1.0; }));
  s.object_translation_direct_mm = Mean(dt);
  s.object_rotation_direct_deg = Mean(dr);
  return s;
}

}  // namespace mct
