// ObjectTracker solves: LM + per-detection outlier rejection, validity checks, and the cold start
// from IPPE candidates (paper eq. 8 ratio) scored on all corners of all cameras.
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/markers/ippe.h"
#include "core/tracking/pose_solver.h"
#include "core/tracking/tracker.h"

namespace mct {
namespace {

bool PoseIsFinite(const Rigid3d& p) {
  return p.rotation.coeffs().allFinite() && p.translation.allFinite() &&
         std::abs(p.rotation.norm() - 1.0) < 1e-6;
}

}  // namespace

// Uses the per-detection squared errors SolvePose left in workspace_ (at the solved pose): every
// detection has 4 corners. The limit is at least outlier_px, so the median is only
// needed when some detection exceeds that.
bool ObjectTracker::RejectOutliers(int* rejected) {
  *rejected = 0;
  const std::vector<double>& sq = workspace_.detection_sq;
  double max_sq = 0.0;
  int used = 0;
  for (size_t d = 0; d < detections_.size(); ++d)
    if (active_[d]) {
      if (!(sq[d] <= max_sq)) max_sq = sq[d];  // a NaN stays (and takes the full test)
      ++used;
    }
  const double threshold = options_.outlier_px;
  if (used < 2 || max_sq <= 4.0 * threshold * threshold) return false;
  scratch_.clear();
  for (size_t d = 0; d < detections_.size(); ++d) {
    rms_[d] = active_[d] ? std::sqrt(sq[d] / 4.0) : 0.0;
    if (active_[d]) scratch_.push_back(rms_[d]);
  }
  const auto mid = scratch_.begin() + (scratch_.size() - 1) / 2;  // lower median
  std::nth_element(scratch_.begin(), mid, scratch_.end());
  const double limit = std::max(options_.outlier_px, options_.outlier_ratio * *mid);
  for (size_t d = 0; d < detections_.size(); ++d)
    if (active_[d] && !(rms_[d] <= limit)) {
      active_[d] = 0;
      ++*rejected;
    }
  return *rejected > 0;
}

ObjectTracker::Attempt ObjectTracker::SolveWithRejection(const Rigid3d& start) {
  Attempt a;
  a.failure = TrackFailure::kNotConverged;
  a.pose = start;
  std::fill(active_.begin(), active_.end(), 1);
  PoseSolveSummary s;
  if (!PoseIsFinite(start) ||
      !SolvePose(cameras_, corners_, active_, options_, &a.pose, &s, &workspace_))
    return a;
  a.iterations = s.iterations;
  a.jacobian_passes = s.jacobian_passes;
  a.chord_passes = s.chord_passes;
  for (int round = 0; round < options_.max_outlier_rounds; ++round) {
    int rejected = 0;
    if (!RejectOutliers(&rejected)) break;
    a.rejected += rejected;
    if (!SolvePose(cameras_, corners_, active_, options_, &a.pose, &s, &workspace_)) return a;
    a.iterations += s.iterations;
    a.jacobian_passes += s.jacobian_passes;
    a.chord_passes += s.chord_passes;
  }
  Finish(s, &a);
  return a;
}

void ObjectTracker::Finish(const PoseSolveSummary& s, Attempt* out) {
  Attempt& a = *out;
  a.valid = false;
  a.failure = TrackFailure::kNotConverged;
  a.detections = a.markers = a.cameras = 0;
  if (!s.converged || !PoseIsFinite(a.pose)) return;

  std::fill(marker_used_.begin(), marker_used_.end(), 0);
  std::fill(camera_used_.begin(), camera_used_.end(), 0);
  for (size_t d = 0; d < detections_.size(); ++d) {
    if (!active_[d]) continue;
    ++a.detections;
    a.markers += !marker_used_[detections_[d].marker];
    a.cameras += !camera_used_[detections_[d].camera];
    marker_used_[detections_[d].marker] = camera_used_[detections_[d].camera] = 1;
  }
  a.corners = 4 * a.detections;
  a.cost = s.cost;
  a.squared_error = s.squared_error;
  a.failure = TrackFailure::kDegenerate;
  if (s.behind > 0 || a.markers < options_.min_markers) return;
  const std::optional<Matrix6d> cov = PoseCovariance(s.H, s.cost, a.corners);
  if (!cov) return;
  a.covariance = *cov;
  if (!(std::sqrt(s.squared_error / a.corners) <= options_.max_rms_px)) {
    a.failure = TrackFailure::kHighResidual;
    return;
  }
  a.failure = TrackFailure::kNone;
  a.valid = true;
}

double ObjectTracker::ScoreAll(const Rigid3d& pose) {
  PoseEvaluation eval;
  EvaluatePose(cameras_, corners_, all_active_, pose, options_, false, &eval);
  return std::isfinite(eval.cost) ? eval.cost : std::numeric_limits<double>::infinity();
}

// On first sight, after loss, or a failed warm start. Its lists are reserved members; only
// OpenCV's IPPE (markers no detection thread solved) allocates.
ObjectTracker::Attempt ObjectTracker::ColdStart(const std::optional<Rigid3d>& prediction,
                                                TrackFailure* failure, int* ippe_solved) {
  using Hypotheses = ColdHypotheses;
  std::vector<Hypotheses>& hyps = cold_hypotheses_;
  hyps.clear();
  for (size_t d = 0; d < detections_.size(); ++d) {
    const Detection& det = detections_[d];
    if (det.hypotheses) {
      hyps.push_back({det.hypotheses->ambiguity_ratio, static_cast<int>(d), *det.hypotheses});
      continue;
    }
    ++*ippe_solved;
    if (auto h = SolveMarkerPose(cameras_[det.camera].camera, det.observation->corners,
                                 markers_[det.marker].size))
      hyps.push_back({h->ambiguity_ratio, static_cast<int>(d), *h});
  }
  // Most unambiguous first, ties in detection order. std::sort, not stable_sort: that one takes
  // a temporary buffer from the heap. A NaN ratio (0 / 0 on exact corners) sorts last.
  const auto key = [](double r) {
    return std::isnan(r) ? -std::numeric_limits<double>::infinity() : r;
  };
  std::sort(hyps.begin(), hyps.end(), [&](const Hypotheses& a, const Hypotheses& b) {
    const double ka = key(a.ratio), kb = key(b.ratio);
    return ka != kb ? ka > kb : a.detection < b.detection;
  });
  using Candidate = ColdCandidate;
  std::vector<Candidate>& candidates = cold_candidates_;
  candidates.clear();
  const int top = std::min<int>(options_.cold_start_detections, hyps.size());
  for (int i = 0; i < top; ++i) {
    const Detection& det = detections_[hyps[i].detection];
    const Rigid3d marker_from_object = markers_[det.marker].object_from_marker.Inverse();
    for (int k = 0; k < hyps[i].h.num_solutions; ++k) {
      const Rigid3d pose =
          rig_from_camera_[det.camera] * hyps[i].h.camera_from_marker[k] * marker_from_object;
      if (PoseIsFinite(pose))
        candidates.push_back({ScoreAll(pose), pose, static_cast<int>(candidates.size())});
    }
  }
  if (prediction)
    candidates.push_back({ScoreAll(*prediction), *prediction, static_cast<int>(candidates.size())});
  Attempt best;
  if (candidates.empty()) {
    if (*failure == TrackFailure::kNone) *failure = TrackFailure::kNoCandidate;
    return best;
  }
  // Lowest score first, ties in the order made (ScoreAll is never NaN: inf instead).
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.score != b.score ? a.score < b.score : a.order < b.order;
  });
  // Candidates scoring within tau_e of the best are ambiguous: refine each, keep the lowest.
  double best_score = std::numeric_limits<double>::infinity();
  int iterations = 0;
  const int refine = std::min<int>(options_.max_refined_candidates, candidates.size());
  for (int i = 0; i < refine; ++i) {
    if (i > 0 && !(candidates[i].score <= options_.tau_e * candidates[0].score)) break;
    Attempt a = SolveWithRejection(candidates[i].pose);
    iterations += a.iterations;
    if (!a.valid) {
      if (i == 0) *failure = a.failure;
      continue;
    }
    const double score = ScoreAll(a.pose);
    if (score < best_score) {
      best_score = score;
      best = a;
      best_active_.assign(active_.begin(), active_.end());
    }
  }
  best.iterations = iterations;
  // The next refinement overwrote active_: restore the accepted attempt's detections.
  if (best.valid) active_.swap(best_active_);
  return best;
}

}  // namespace mct
