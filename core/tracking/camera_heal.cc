// HealCamera: the camera's pose by the tracker's robust LM with the roles swapped (camera_heal.h).
#include "core/tracking/camera_heal.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "core/base/median.h"
#include "core/tracking/pose_solver.h"

namespace mct {
namespace {

// The detections' corners in the rig frame, one "camera" at the identity (the PoseCorner's
// p_object is then a rig point and SolvePose's unknown is camera_from_rig).
struct RigCorners {
  std::vector<TrackerCamera> camera;
  std::vector<PoseCorner> corners;
  int detections = 0;
};

RigCorners ToRigCorners(const Calibration& cal, int camera, std::span<const HealDetection> list) {
  RigCorners rc;
  rc.camera.push_back(
      {cal.cameras[camera].camera, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()});
  for (const HealDetection& d : list) {
    if (d.object < 0 || d.object >= static_cast<int>(cal.objects.size())) continue;
    const MarkerPlacement* m = cal.objects[d.object].Find(d.marker_id);
    if (!m) continue;
    const auto local = MarkerCorners(m->size);
    const Rigid3d rig_from_marker = d.rig_from_object * m->object_from_marker;
    for (int l = 0; l < 4; ++l)
      rc.corners.push_back({rig_from_marker * local[l], d.corners[l], 0, rc.detections});
    ++rc.detections;
  }
  return rc;
}

// Per-detection corner RMS at camera_from_rig; only the active ones when active is not empty.
std::vector<double> Rms(const RigCorners& rc, const std::vector<char>& active,
                        const Rigid3d& camera_from_rig) {
  std::vector<double> rms(rc.detections);
  std::vector<int> counts(rc.detections);
  DetectionRms(rc.camera, rc.corners, active, camera_from_rig, &rms, &counts);
  std::vector<double> out;
  for (int d = 0; d < rc.detections; ++d)
    if (active.empty() || active[d]) out.push_back(rms[d]);
  return out;
}

}  // namespace

bool CameraHealOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (fit_sets < 1 || validation_sets < 1) return fail("fit_sets and validation_sets must be >= 1");
  if (min_detections < 2) return fail("min_detections must be >= 2");
  if (!(accept_ratio >= 1.0) || !std::isfinite(accept_ratio))
    return fail("accept_ratio must be >= 1");
  if (!(min_baseline_px > 0.0) || !(max_move_m > 0.0) || !(max_turn_deg > 0.0) ||
      !(outlier_px > 0.0))
    return fail("min_baseline_px, max_move_m, max_turn_deg and outlier_px must be positive");
  return true;
}

CameraHealSummary HealCamera(const Calibration& cal, int camera, std::span<const HealDetection> fit,
                             int fit_sets, std::span<const HealDetection> validation,
                             int validation_sets, double baseline_px, const CameraHealOptions& o) {
  CameraHealSummary s;
  s.baseline_px = baseline_px;
  if (camera < 0 || camera >= static_cast<int>(cal.cameras.size())) {
    s.why = "no such camera";
    return s;
  }
  const Rigid3d calibrated = cal.cameras[camera].rig_from_camera;
  s.rig_from_camera = calibrated;
  if (fit_sets < o.fit_sets || validation_sets < o.validation_sets) {
    s.why = "too few frame sets (" + std::to_string(fit_sets) + " fitted, " +
            std::to_string(validation_sets) + " to validate; " + std::to_string(o.fit_sets) +
            " and " + std::to_string(o.validation_sets) + " needed)";
    return s;
  }
  RigCorners rc = ToRigCorners(cal, camera, fit);
  if (rc.detections < o.min_detections) {
    s.why = "too few detections (" + std::to_string(rc.detections) + ")";
    return s;
  }
  TrackerOptions lm;
  lm.max_iterations = 50;
  std::vector<char> active(rc.detections, 1);
  Rigid3d camera_from_rig = calibrated.Inverse();
  for (int round = 0; round < 2; ++round) {
    PoseSolveSummary ps;
    if (!SolvePose(rc.camera, rc.corners, active, lm, &camera_from_rig, &ps) || !ps.converged ||
        ps.behind > 0) {
      s.why = "the re-solve did not converge";
      return s;
    }
    s.iterations += ps.iterations;
    if (round == 1) break;
    // One round of outlier rejection: a wrong detection, a pose of the others that was off.
    std::vector<double> rms(rc.detections);
    std::vector<int> counts(rc.detections);
    DetectionRms(rc.camera, rc.corners, active, camera_from_rig, &rms, &counts);
    const double median = LowerMedian(Rms(rc, active, camera_from_rig));
    for (int d = 0; d < rc.detections; ++d)
      if (rms[d] > o.outlier_px && rms[d] > 3.0 * median) {
        active[d] = 0;
        ++s.rejected;
      }
    if (s.rejected == 0) break;
  }
  s.fit_detections = rc.detections - s.rejected;
  s.fit_rms_px = LowerMedian(Rms(rc, active, camera_from_rig));
  const Rigid3d healed = camera_from_rig.Inverse();
  s.moved_m = (healed.translation - calibrated.translation).norm();
  s.turned_deg = RotationAngleBetween(healed, calibrated) * 180.0 / std::numbers::pi;
  const double limit = o.accept_ratio * std::max(baseline_px, o.min_baseline_px);
  const RigCorners vc = ToRigCorners(cal, camera, validation);
  s.validation_detections = vc.detections;
  s.before_px = LowerMedian(Rms(vc, {}, calibrated.Inverse()));
  s.after_px = LowerMedian(Rms(vc, {}, camera_from_rig));
  char buf[160];
  if (s.fit_detections < o.min_detections) {
    s.why = "too many outliers (" + std::to_string(s.rejected) + " of " +
            std::to_string(rc.detections) + " detections)";
  } else if (!(s.fit_rms_px <= limit)) {
    std::snprintf(buf, sizeof buf, "a bad fit: %.2f px on the fitted sets, above %.2f px",
                  s.fit_rms_px, limit);
    s.why = buf;
  } else if (s.moved_m > o.max_move_m || s.turned_deg > o.max_turn_deg) {
    std::snprintf(buf, sizeof buf, "a move of %.1f mm, %.2f deg is not a bump", s.moved_m * 1e3,
                  s.turned_deg);
    s.why = buf;
  } else if (vc.detections < 1 || !(s.after_px <= limit) || !(s.after_px < s.before_px)) {
    std::snprintf(buf, sizeof buf,
                  "not confirmed on the later frame sets: %.2f px there (calibrated %.2f px, "
                  "limit %.2f px)",
                  s.after_px, s.before_px, limit);
    s.why = buf;
  } else {
    s.ok = true;
    s.rig_from_camera = healed;
  }
  return s;
}

}  // namespace mct
