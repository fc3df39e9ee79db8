// ObjectTracker::PredictMarkerCorners: camera_from_marker = camera_from_rig * rig_from_object(t)
// * object_from_marker; the marker faces the camera when its +z normal points towards the camera
// centre: -n . c / |c| > min_cos with c the marker centre in camera coordinates.
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/tracking/tracker.h"

namespace mct {

// (1.1 x the largest normalised radius of the image corners)^2; +inf if one does not unproject.
double FieldOfViewR2(const Camera& camera) {
  double r2 = 0.0;
  for (double u : {0.0, camera.width - 1.0})
    for (double v : {0.0, camera.height - 1.0}) {
      Eigen::Vector2d xy;
      if (!Unproject(camera, Eigen::Vector2d(u, v), &xy))
        return std::numeric_limits<double>::infinity();
      r2 = std::max(r2, xy.squaredNorm());
    }
  return 1.21 * r2;
}

void ObjectTracker::PredictMarkerCorners(int64_t t_ns, int camera_index,
                                         std::vector<MarkerPrediction>* out) const {
  out->clear();
  AppendMarkerPredictions(t_ns, camera_index, out);
}

void ObjectTracker::AppendMarkerPredictions(int64_t t_ns, int camera_index,
                                            std::vector<MarkerPrediction>* out) const {
  if (state_ != TrackState::kTracking) return;
  if (camera_index < 0 || camera_index >= static_cast<int>(cameras_.size())) return;
  const std::optional<Rigid3d> rig_from_object = Predict(t_ns);
  if (!rig_from_object) return;
  const TrackerCamera& tc = cameras_[camera_index];
  const Eigen::Matrix3d R =
      tc.camera_from_rig_R * rig_from_object->rotation.toRotationMatrix();  // camera_from_object
  const Eigen::Vector3d t =
      tc.camera_from_rig_R * rig_from_object->translation + tc.camera_from_rig_t;
  const double margin = options_.prediction_margin_px;
  const double u_max = tc.camera.width - 1.0 - margin, v_max = tc.camera.height - 1.0 - margin;
  for (const MarkerModel& m : markers_) {
    const Eigen::Vector3d centre = R * m.object_from_marker.translation + t;
    const Eigen::Vector3d normal = R * (m.object_from_marker.rotation * Eigen::Vector3d::UnitZ());
    const double distance = centre.norm();
    if (!(distance > 0.0) || !(-normal.dot(centre) > options_.prediction_min_facing_cos * distance))
      continue;
    MarkerPrediction p;
    p.id = m.id;
    bool visible = true;
    for (int l = 0; l < 4 && visible; ++l) {
      Eigen::Vector2d& uv = p.corners[l];
      const Eigen::Vector3d p_cam = R * m.corners_object[l] + t;
      // Outside the calibrated field of view a radtan polynomial can fold back into the image.
      const bool in_view = p_cam.z() > 0.0 && p_cam.head<2>().squaredNorm() <=
                                                  fov_r2_[camera_index] * p_cam.z() * p_cam.z();
      visible = in_view && Project(tc.camera, p_cam, &uv) && uv.x() >= margin && uv.y() >= margin &&
                uv.x() <= u_max && uv.y() <= v_max;
    }
    if (visible) out->push_back(p);
  }
}

}  // namespace mct
