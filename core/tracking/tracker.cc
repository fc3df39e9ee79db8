// ObjectTracker: input gathering, the state machine and the motion model. The solves (warm
// start, outlier rejection, cold start) are in tracker_solve.cc.
#include "core/tracking/tracker.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace mct {

const char* TrackStateName(TrackState state) {
  switch (state) {
    case TrackState::kSearching:
      return "searching";
    case TrackState::kTracking:
      return "tracking";
    case TrackState::kLost:
      return "lost";
  }
  return "?";
}

const char* TrackFailureName(TrackFailure failure) {
  switch (failure) {
    case TrackFailure::kNone:
      return "none";
    case TrackFailure::kNoDetections:
      return "no-detections";
    case TrackFailure::kNoCandidate:
      return "no-candidate";
    case TrackFailure::kNotConverged:
      return "not-converged";
    case TrackFailure::kDegenerate:
      return "degenerate";
    case TrackFailure::kHighResidual:
      return "high-residual";
    case TrackFailure::kAmbiguous:
      return "ambiguous";
  }
  return "?";
}

TrajectoryRow ToTrajectoryRow(const TrackSummary& summary, const std::string& object,
                              int64_t frame) {
  TrajectoryRow row;
  row.frame = frame;
  row.t_ns = summary.t_ns;
  row.object = object;
  row.rig_from_object = summary.rig_from_object;
  row.rms_px = summary.rms_px;
  row.cameras = summary.cameras;
  row.markers = summary.markers;
  return row;
}

Status ObjectTracker::Validate(const Calibration& calibration, int object_index,
                               const TrackerOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError("tracker options: " + why);
  if (object_index < 0 || object_index >= static_cast<int>(calibration.objects.size()))
    return MakeError("tracker: no object with index " + std::to_string(object_index));
  const RigidObject& object = calibration.objects[object_index];
  if (object.markers.empty())
    return MakeError("tracker: object '" + object.id + "' has no markers");
  for (const MarkerPlacement& m : object.markers)
    if (!(m.size > 0.0) || !std::isfinite(m.size))
      return MakeError("tracker: marker " + std::to_string(m.id) + " has no positive size");
  if (calibration.cameras.empty()) return MakeError("tracker: calibration has no cameras");
  for (const CalibratedCamera& c : calibration.cameras)
    if (!c.camera.Check(&why)) return MakeError("tracker: camera '" + c.camera.id + "': " + why);
  return OkStatus();
}

ObjectTracker::ObjectTracker(const Calibration& calibration, int object_index,
                             const TrackerOptions& options)
    : options_(options) {
  assert(Validate(calibration, object_index, options).ok());
  const RigidObject& object = calibration.objects[object_index];
  object_id_ = object.id;
  for (const CalibratedCamera& c : calibration.cameras) {
    const Rigid3d camera_from_rig = c.rig_from_camera.Inverse();
    cameras_.push_back(
        {c.camera, camera_from_rig.rotation.toRotationMatrix(), camera_from_rig.translation});
    rig_from_camera_.push_back(c.rig_from_camera);
    fov_r2_.push_back(FieldOfViewR2(c.camera));
  }
  for (const MarkerPlacement& m : object.markers) {
    MarkerModel model{m.id, m.size, m.object_from_marker, {}};
    const auto local = MarkerCorners(m.size);
    for (int l = 0; l < 4; ++l) model.corners_object[l] = m.object_from_marker * local[l];
    markers_.push_back(model);
  }
  std::sort(markers_.begin(), markers_.end(),
            [](const MarkerModel& a, const MarkerModel& b) { return a.id < b.id; });
  const size_t max_detections = cameras_.size() * markers_.size();
  detections_.reserve(max_detections);
  corners_.reserve(4 * max_detections);
  active_.reserve(max_detections);
  all_active_.reserve(max_detections);
  best_active_.reserve(max_detections);
  // A cold start after a loss mid-run must not allocate either (DaemonAlloc under load).
  cold_hypotheses_.reserve(max_detections);
  cold_candidates_.reserve(2 * max_detections + 1);
  rms_.reserve(max_detections);
  scratch_.reserve(max_detections);
  workspace_.Resize(4 * max_detections, max_detections);
  marker_used_.assign(markers_.size(), 0);
  camera_used_.assign(cameras_.size(), 0);
  excluded_.assign(cameras_.size(), 0);
  excluded_corners_.reserve(4 * max_detections);
  excluded_cameras_.reserve(max_detections);
  loo_r_.resize(4 * max_detections);
  loo_J_.resize(4 * max_detections);
  loo_front_.resize(4 * max_detections);
  loo_H_.resize(cameras_.size());
  loo_g_.resize(cameras_.size());
  loo_dx_.resize(cameras_.size());
  loo_Hinv_.resize(cameras_.size());
  loo_camera_.resize(cameras_.size());
}

void ObjectTracker::SetExcludedCameras(std::span<const char> excluded) {
  for (size_t c = 0; c < excluded_.size(); ++c) excluded_[c] = c < excluded.size() && excluded[c];
}

void ObjectTracker::SetRigFromCamera(int c, const Rigid3d& rig_from_camera) {
  if (c < 0 || c >= static_cast<int>(cameras_.size())) return;
  const Rigid3d camera_from_rig = rig_from_camera.Inverse();
  cameras_[c].camera_from_rig_R = camera_from_rig.rotation.toRotationMatrix();
  cameras_[c].camera_from_rig_t = camera_from_rig.translation;
  rig_from_camera_[c] = rig_from_camera;
}

int ObjectTracker::MarkerSlot(int marker_id) const {
  auto it = std::lower_bound(markers_.begin(), markers_.end(), marker_id,
                             [](const MarkerModel& m, int id) { return m.id < id; });
  if (it == markers_.end() || it->id != marker_id) return -1;
  return static_cast<int>(it - markers_.begin());
}

void ObjectTracker::Gather(
    std::span<const std::vector<MarkerObservation>> per_camera,
    std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
    TrackSummary* summary) {
  detections_.clear();
  corners_.clear();
  excluded_corners_.clear();
  excluded_cameras_.clear();
  const size_t num_cameras = std::min(per_camera.size(), cameras_.size());
  for (size_t c = 0; c < num_cameras; ++c)
    for (size_t j = 0; j < per_camera[c].size(); ++j) {
      const MarkerObservation& obs = per_camera[c][j];
      const int slot = MarkerSlot(obs.id);
      if (slot < 0) continue;
      bool finite = true;
      for (const Eigen::Vector2d& uv : obs.corners) finite = finite && uv.allFinite();
      if (!finite) {
        ++summary->invalid_detections;
        continue;
      }
      if (excluded_[c]) {
        const int e = static_cast<int>(excluded_cameras_.size());
        excluded_cameras_.push_back(static_cast<int>(c));
        for (int l = 0; l < 4; ++l)
          excluded_corners_.push_back(
              {markers_[slot].corners_object[l], obs.corners[l], static_cast<int>(c), e});
        ++summary->excluded_detections;
        continue;
      }
      const int d = static_cast<int>(detections_.size());
      const MarkerPoseHypotheses* h = nullptr;
      if (c < hypotheses.size() && j < hypotheses[c].size() && hypotheses[c][j])
        h = &*hypotheses[c][j];
      detections_.push_back({static_cast<int>(c), slot, &obs, h});
      for (int l = 0; l < 4; ++l)
        corners_.push_back(
            {markers_[slot].corners_object[l], obs.corners[l], static_cast<int>(c), d});
    }
  const size_t n = detections_.size();
  active_.assign(n, 1);
  all_active_.assign(n, 1);
  rms_.assign(n, 0.0);
  workspace_.Resize(corners_.size(), n);
}

TrackSummary ObjectTracker::Track(std::span<const std::vector<MarkerObservation>> per_camera,
                                  int64_t t_ns) {
  return Track(per_camera, {}, t_ns);
}

TrackSummary ObjectTracker::Track(
    std::span<const std::vector<MarkerObservation>> per_camera,
    std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses, int64_t t_ns) {
  return Track(per_camera, hypotheses, {}, t_ns);
}

TrackSummary ObjectTracker::Track(
    std::span<const std::vector<MarkerObservation>> per_camera,
    std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
    std::span<const int64_t> camera_offset_ns, int64_t t_ns) {
  TrackSummary summary;
  summary.t_ns = t_ns;
  Gather(per_camera, hypotheses, &summary);
  if (detections_.empty()) {
    Miss(TrackFailure::kNoDetections, &summary);
    return summary;
  }
  if (options_.skew_compensation && !camera_offset_ns.empty())
    summary.skew_moved = CompensateSkew(camera_offset_ns, t_ns);
  const std::optional<Rigid3d> prediction =
      state_ == TrackState::kTracking ? Predict(t_ns) : std::nullopt;
  const bool extrapolated = prediction && Extrapolates(t_ns);
  TrackFailure failure = TrackFailure::kNone;
  if (prediction) {
    Attempt warm = SolveWithRejection(*prediction);
    // Losing more than half of the detections suggests a wrong minimum: try a cold start too.
    if (warm.valid && 2 * warm.rejected <= static_cast<int>(detections_.size())) {
      // An ambiguous single view is not re-solved from IPPE: its candidates have the same flip.
      CheckAmbiguity(prediction, t_ns, &warm);
      summary.ambiguity_ratio = warm.ambiguity_ratio;
      if (!warm.valid) {
        summary.iterations += warm.iterations;
        Miss(warm.failure, &summary);
        return summary;
      }
      Accept(warm, t_ns, &summary);
      RestartVelocityAfterJump(prediction, extrapolated, &summary);
      return summary;
    }
    summary.iterations += warm.iterations;
    failure = warm.failure;
  }
  const int warm_iterations = summary.iterations;
  Attempt cold = ColdStart(prediction, &failure, &summary.ippe_solved);
  if (cold.valid) {
    CheckAmbiguity(prediction, t_ns, &cold);
    summary.ambiguity_ratio = cold.ambiguity_ratio;
    if (!cold.valid) failure = cold.failure;
  }
  if (!cold.valid) {
    summary.iterations += cold.iterations;
    Miss(failure, &summary);
    return summary;
  }
  Accept(cold, t_ns, &summary);
  RestartVelocityAfterJump(prediction, extrapolated, &summary);
  summary.iterations += warm_iterations;
  summary.cold_start = true;
  return summary;
}

void ObjectTracker::UsedObservations(std::vector<int>* camera_indices,
                                     std::vector<int>* marker_ids) const {
  camera_indices->clear();
  marker_ids->clear();
  // The last Track() returned a pose exactly when it left the state tracking with no miss
  // (Accept); active_ is then that pose's detection set.
  if (state_ != TrackState::kTracking || misses_ != 0) return;
  for (size_t d = 0; d < detections_.size(); ++d) {
    if (!active_[d]) continue;
    camera_indices->push_back(detections_[d].camera);
    marker_ids->push_back(markers_[detections_[d].marker].id);
  }
  for (std::vector<int>* v : {camera_indices, marker_ids}) {
    std::sort(v->begin(), v->end());
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }
}

void ObjectTracker::Accept(const Attempt& a, int64_t t_ns, TrackSummary* summary) {
  summary->has_pose = true;
  summary->rig_from_object = a.pose;
  summary->covariance = a.covariance;
  summary->rms_px = a.corners > 0 ? std::sqrt(a.squared_error / a.corners) : 0.0;
  summary->cost = a.cost;
  summary->cameras = a.cameras;
  summary->markers = a.markers;
  summary->detections = a.detections;
  summary->corners = a.corners;
  summary->iterations = a.iterations;
  summary->jacobian_passes = a.jacobian_passes;
  summary->chord_passes = a.chord_passes;
  summary->outliers_rejected = a.rejected;
  summary->ambiguity_ratio = a.ambiguity_ratio;
  summary->failure = TrackFailure::kNone;
  if (has_last_) {
    prev_pose_ = last_pose_;
    prev_t_ns_ = last_t_ns_;
    has_prev_ = true;
  }
  last_pose_ = a.pose;
  last_t_ns_ = t_ns;
  if (!a.by_prediction) {
    has_anchor_ = true;
    anchor_t_ns_ = t_ns;
  }
  has_last_ = true;
  misses_ = 0;
  state_ = TrackState::kTracking;
  summary->state = state_;
}

void ObjectTracker::Miss(TrackFailure failure, TrackSummary* summary) {
  summary->has_pose = false;
  summary->failure = failure;
  if (state_ == TrackState::kTracking && ++misses_ >= options_.lost_after_frames) {
    state_ = TrackState::kLost;
    has_prev_ = false;  // the velocity is stale once lost
  }
  summary->state = state_;
}

bool ObjectTracker::Extrapolates(int64_t t_ns) const {
  if (!has_last_ || options_.motion_model != MotionModel::kConstantVelocity || !has_prev_)
    return false;
  const int64_t gap = t_ns - last_t_ns_;
  const int64_t span = last_t_ns_ - prev_t_ns_;
  return gap >= 0 && gap <= options_.max_prediction_gap_ns && span > 0 &&
         span <= options_.max_prediction_gap_ns;
}

// Both distances frame-free: the rotation angle and the origin's shift (a left perturbation's
// translation part would mix in the rotation about the rig origin).
void ObjectTracker::RestartVelocityAfterJump(const std::optional<Rigid3d>& prediction,
                                             bool extrapolated, TrackSummary* summary) {
  const double k = options_.velocity_restart_factor;
  if (!prediction || !extrapolated || !has_prev_ || k <= 0.0) return;
  // prev_pose_ is the pose the prediction extrapolated from (Accept moved it there).
  const double step_rad = RotationAngleBetween(prev_pose_, *prediction);
  const double step_m = (prediction->translation - prev_pose_.translation).norm();
  const double miss_rad = RotationAngleBetween(*prediction, last_pose_);
  const double miss_m = (last_pose_.translation - prediction->translation).norm();
  const bool jump =
      miss_rad > std::max(k * step_rad, options_.velocity_restart_min_deg * M_PI / 180.0) ||
      miss_m > std::max(k * step_m, options_.velocity_restart_min_m);
  if (!jump) return;
  has_prev_ = false;  // the next Predict() is last_pose_; the next Accept() makes a new pair
  summary->velocity_restarted = true;
}

std::optional<Rigid3d> ObjectTracker::Predict(int64_t t_ns) const {
  if (!has_last_) return std::nullopt;
  if (!Extrapolates(t_ns)) return last_pose_;
  const int64_t gap = t_ns - last_t_ns_;
  const int64_t span = last_t_ns_ - prev_t_ns_;
  const Vector6d step = PerturbationBetween(prev_pose_, last_pose_) *
                        (static_cast<double>(gap) / static_cast<double>(span));
  return ApplyPerturbation(last_pose_, step);
}

void ObjectTracker::Reset() {
  state_ = TrackState::kSearching;
  misses_ = 0;
  has_last_ = has_prev_ = false;
  has_anchor_ = false;
}

}  // namespace mct
