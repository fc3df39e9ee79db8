// ObjectTracker::CheckAmbiguity: the two-fold ambiguity of a single camera's view. Markers seen
// at a distance from one camera project (to first order, weak perspective) the same when their
// plane is reflected about the line of sight through them: the second IPPE solution of one
// marker, and of a coplanar set of markers. Two cameras apart already tell these apart (the flip
// about one camera's line of sight moves the target in the other's image by ~ the flip angle x
// the baseline), so only single-camera poses are tested.
#include <cmath>
#include <limits>

#include "core/tracking/tracker.h"

namespace mct {
namespace {

// The flipped minimum converged back to the accepted one when it is within this Mahalanobis
// distance (sigma units, under the accepted pose's covariance): one minimum, no ambiguity.
constexpr double kSameMinimumSigma = 3.0;
// The anchored prediction chooses a minimum when the other is this many times farther from it
// (rotation angle): the two minima are a flip apart, the prediction's error is the motion
// model's over at most max_prediction_gap_ns.
constexpr double kPredictionMargin = 3.0;

}  // namespace

void ObjectTracker::CheckAmbiguity(const std::optional<Rigid3d>& prediction, int64_t t_ns,
                                   Attempt* a) {
  a->ambiguity_ratio = std::numeric_limits<double>::infinity();
  if (!a->valid || a->cameras != 1 || !(options_.min_ambiguity_ratio > 1.0)) return;
  int camera = -1;
  for (size_t d = 0; d < detections_.size(); ++d)
    if (active_[d]) camera = detections_[d].camera;
  // Camera frame: the used corners' centroid m and their markers' mean face normal n.
  const TrackerCamera& cam = cameras_[camera];
  const Eigen::Matrix3d R_co = cam.camera_from_rig_R * a->pose.rotation.toRotationMatrix();
  const Eigen::Vector3d t_co = cam.camera_from_rig_R * a->pose.translation + cam.camera_from_rig_t;
  Eigen::Vector3d m = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
  int count = 0;
  for (size_t d = 0; d < detections_.size(); ++d) {
    if (!active_[d]) continue;
    const MarkerModel& marker = markers_[detections_[d].marker];
    for (const Eigen::Vector3d& p : marker.corners_object) m += R_co * p + t_co;
    count += 4;
    n += R_co * (marker.object_from_marker.rotation * Eigen::Vector3d::UnitZ());
  }
  m /= count;
  const Eigen::Vector3d v = -m.normalized();  // towards the camera
  if (n.dot(v) < 0.0) n = -n;
  const Eigen::Vector3d axis = n.cross(v);
  const double s = axis.norm(), c = n.dot(v);
  if (!(s > 1e-9)) return;  // seen face on: the two minima coincide
  // Reflect n about v: rotate by twice the angle between them, about the centroid.
  const Eigen::Matrix3d R_flip = Eigen::AngleAxisd(2.0 * std::atan2(s, c), axis / s).matrix();
  const Eigen::Matrix3d R_rc = rig_from_camera_[camera].rotation.toRotationMatrix();
  const Eigen::Matrix3d R_alt = R_rc * R_flip * R_co;
  const Eigen::Vector3d t_alt =
      R_rc * (R_flip * (t_co - m) + m) + rig_from_camera_[camera].translation;
  Attempt b = *a;
  b.pose = Rigid3d(Eigen::Quaterniond(R_alt).normalized(), t_alt);
  PoseSolveSummary ps;
  if (!SolvePose(cameras_, corners_, active_, options_, &b.pose, &ps, &workspace_)) return;
  a->iterations += ps.iterations;
  Finish(ps, &b);
  if (!b.valid) return;  // no second minimum there (behind the camera, not converged, ...)
  const Vector6d delta = PerturbationBetween(a->pose, b.pose);
  if (delta.dot(a->covariance.ldlt().solve(delta)) < kSameMinimumSigma * kSameMinimumSigma) return;
  b.iterations = a->iterations;
  b.jacobian_passes = a->jacobian_passes + ps.jacobian_passes;
  b.chord_passes = a->chord_passes + ps.chord_passes;
  if (b.cost < a->cost) std::swap(*a, b);  // the flip explains the corners better: report it
  a->ambiguity_ratio = a->cost > 0.0 ? b.cost / a->cost : std::numeric_limits<double>::infinity();
  if (a->ambiguity_ratio >= options_.min_ambiguity_ratio) return;
  // A prediction extrapolated from an unambiguous pose at most max_ambiguous_bridge_ns ago, with
  // every set since then posed (each ambiguous one chosen this way): a bounded run of ambiguous
  // sets is bridged on the motion model, whose error over the run stays far below the flip.
  const bool anchored = prediction && has_anchor_ && misses_ == 0 &&
                        t_ns - last_t_ns_ <= options_.max_prediction_gap_ns &&
                        t_ns - anchor_t_ns_ <= options_.max_ambiguous_bridge_ns;
  if (anchored) {
    const double da = RotationAngleBetween(a->pose, *prediction);
    const double db = RotationAngleBetween(b.pose, *prediction);
    if (db > kPredictionMargin * da || da > kPredictionMargin * db) {
      if (da > db) std::swap(*a, b);
      a->ambiguity_ratio =  // below 1 when the prediction chose the higher minimum
          a->cost > 0.0 ? b.cost / a->cost : std::numeric_limits<double>::infinity();
      a->by_prediction = true;
      return;
    }
  }
  a->valid = false;
  a->failure = TrackFailure::kAmbiguous;
}

}  // namespace mct
