// ObjectTracker::CompensateSkew: a camera exposed dt after the frame set's time t saw the object
// at pose P(t + dt); its corners are moved by Project(P(t)) - Project(P(t + dt)), both poses from
// the constant-velocity model (the last two accepted poses). Only the difference of the two
// predictions enters, so an error in the predicted pose itself cancels to first order; what
// remains is the velocity's error times dt.
#include <algorithm>
#include <cmath>

#include "core/tracking/tracker.h"

namespace mct {

int ObjectTracker::CompensateSkew(std::span<const int64_t> camera_offset_ns, int64_t t_ns) {
  // Triggered cameras (every offset 0): nothing to move, no pose arithmetic per set.
  if (std::all_of(camera_offset_ns.begin(), camera_offset_ns.end(),
                  [](int64_t dt) { return dt == 0; }))
    return 0;
  if (state_ != TrackState::kTracking || !has_prev_ ||
      options_.motion_model != MotionModel::kConstantVelocity)
    return 0;
  const int64_t span = last_t_ns_ - prev_t_ns_;
  const int64_t gap = t_ns - last_t_ns_;
  if (span <= 0 || span > options_.max_prediction_gap_ns || gap > options_.max_prediction_gap_ns)
    return 0;
  // Pose change per ns (left perturbation of the last pose, as Predict()).
  const Vector6d per_ns = PerturbationBetween(prev_pose_, last_pose_) / static_cast<double>(span);
  const Rigid3d at_set = ApplyPerturbation(last_pose_, per_ns * static_cast<double>(gap));
  const Eigen::Matrix3d R_set = at_set.rotation.toRotationMatrix();
  int moved = 0, last_detection = -1, cam_of_pose = -1;
  Rigid3d at_cam;  // P(t + dt) of camera cam_of_pose (corners come grouped by camera)
  Eigen::Matrix3d R_cam;
  for (PoseCorner& pc : corners_) {
    const size_t c = static_cast<size_t>(pc.camera);
    const int64_t dt = c < camera_offset_ns.size() ? camera_offset_ns[c] : 0;
    if (dt == 0) continue;
    if (pc.camera != cam_of_pose) {
      at_cam = ApplyPerturbation(last_pose_, per_ns * static_cast<double>(gap + dt));
      R_cam = at_cam.rotation.toRotationMatrix();
      cam_of_pose = pc.camera;
    }
    const TrackerCamera& tc = cameras_[c];
    const Eigen::Vector3d p_set =
        tc.camera_from_rig_R * (R_set * pc.p_object + at_set.translation) + tc.camera_from_rig_t;
    const Eigen::Vector3d p_cam =
        tc.camera_from_rig_R * (R_cam * pc.p_object + at_cam.translation) + tc.camera_from_rig_t;
    Eigen::Vector2d uv_set, uv_cam;
    if (!Project(tc.camera, p_set, &uv_set) || !Project(tc.camera, p_cam, &uv_cam)) continue;
    const Eigen::Vector2d shift = uv_set - uv_cam;
    if (!shift.allFinite()) continue;
    pc.uv += shift;
    if (pc.detection != last_detection) ++moved;
    last_detection = pc.detection;
  }
  return moved;
}

}  // namespace mct
