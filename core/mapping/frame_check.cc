// The flip check scores a candidate with PoseCost (Huber per corner, delta = huber_px) over every
// mapped detection of the frame; candidates are ranked unrefined (early exit above the K-th best),
// the best K distinct from the current pose are refined, and the best refined one replaces the
// current pose when its cost is below max_cost_ratio times the current cost.
#include "core/mapping/frame_check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/geometry/calibration.h"
#include "core/mapping/frame_poses.h"
#include "core/mapping/initializer.h"
#include "core/mapping/parallel.h"

namespace mct::mapping {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// Best alternative pose of one frame and its cost, or cost = +inf if none is distinct.
std::pair<double, Rigid3d> BestAlternative(const MapState& state, const HypothesisSet& hyps,
                                           int frame, const std::vector<PoseObservation>& obs,
                                           const FrameCheckOptions& o) {
  const Rigid3d& current = state.rig_from_object[frame];
  const double min_angle = o.min_rotation_deg * kDegToRad;
  std::vector<std::pair<double, Rigid3d>> top;  // ascending cost, at most candidates_refined
  const double inf = std::numeric_limits<double>::infinity();
  for (int k = hyps.frame_begin[frame]; k < hyps.frame_begin[frame + 1]; ++k) {
    const Detection& d = hyps.detections[k];
    if (!DetectionMapped(state, d)) continue;
    const Rigid3d rig_from_camera = state.camera_from_rig[d.camera].Inverse();
    const Rigid3d marker_from_object = state.object_from_marker.at(d.marker).Inverse();
    // Both IPPE solutions, also when eq. 9 dropped one (see Detection::num_solutions).
    for (int h = 0; h < std::max(d.num_hypotheses, d.num_solutions); ++h) {
      const Rigid3d cand = rig_from_camera * d.camera_from_marker[h] * marker_from_object;
      if (RotationAngleBetween(cand, current) < min_angle) continue;
      bool duplicate = false;  // the same basin as a kept candidate: keep the cheaper one only
      for (const auto& t : top) duplicate |= RotationAngleBetween(cand, t.second) < min_angle;
      const bool full = static_cast<int>(top.size()) >= o.candidates_refined;
      const double bound = full ? top.back().first : inf;
      const double c = PoseCost(obs, cand, o.huber_px, bound);
      if (!(c < bound)) continue;
      if (duplicate) {
        auto it = std::find_if(top.begin(), top.end(), [&](const auto& t) {
          return RotationAngleBetween(cand, t.second) < min_angle;
        });
        if (c >= it->first) continue;
        top.erase(it);
      } else if (full) {
        top.pop_back();
      }
      top.insert(std::upper_bound(top.begin(), top.end(), c,
                                  [](double v, const auto& t) { return v < t.first; }),
                 {c, cand});
    }
  }
  std::pair<double, Rigid3d> best{inf, current};
  for (const auto& [cost, cand] : top) {
    const Rigid3d refined = RefinePose(obs, cand, o.huber_px, o.refine_iterations);
    const double c = PoseCost(obs, refined, o.huber_px, inf);
    if (c < best.first && RotationAngleBetween(refined, current) >= min_angle) best = {c, refined};
  }
  return best;
}

}  // namespace

bool FrameCheckOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(huber_px > 0.0)) return fail("huber_px must be > 0");
  if (!(min_rotation_deg > 0.0)) return fail("min_rotation_deg must be > 0");
  if (!(max_cost_ratio > 0.0 && max_cost_ratio < 1.0)) return fail("max_cost_ratio in (0, 1)");
  if (candidates_refined < 1) return fail("candidates_refined must be >= 1");
  if (refine_iterations < 1) return fail("refine_iterations must be >= 1");
  if (!(ambiguous_rms_factor >= 1.0)) return fail("ambiguous_rms_factor must be >= 1");
  if (!(ambiguous_floor_px >= 0.0)) return fail("ambiguous_floor_px must be >= 0");
  if (max_neighbour_gap_ns < 0) return fail("max_neighbour_gap_ns must be >= 0");
  if (geometry_threads < 0) return fail("geometry_threads must be >= 0 (0: one per core)");
  return true;
}

namespace {

// Rotation distance of `pose` to the nearest unambiguous posed frames before and after f (within
// the time gap); -1 if there is none.
double NeighbourDistance(const MapState& st, const std::vector<bool>& ambiguous,
                         const std::vector<int64_t>& t_ns, int f, int64_t max_gap,
                         const Rigid3d& pose) {
  double sum = 0.0;
  int n = 0;
  for (int dir : {-1, 1}) {
    for (int g = f + dir; g >= 0 && g < static_cast<int>(t_ns.size()); g += dir) {
      if (std::abs(t_ns[g] - t_ns[f]) > max_gap) break;
      if (!st.frame_posed[g] || ambiguous[g]) continue;
      sum += RotationAngleBetween(pose, st.rig_from_object[g]);
      ++n;
      break;
    }
  }
  return n > 0 ? sum / n : -1.0;
}

void Replace(const HypothesisSet& hyps, int f, const Rigid3d& pose, MapState* state) {
  state->rig_from_object[f] = pose;
  for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k)
    if (DetectionMapped(*state, hyps.detections[k])) state->detection_active[k] = true;
}

// One frame's score against its alternatives: kReplace (pose wins outright), kAmbiguous (pose
// is as good: the neighbours decide), else kKeep. Reads the state only.
enum class Score : char { kKeep, kReplace, kAmbiguous };
struct FrameScore {
  bool checked = false;
  Score score = Score::kKeep;
  Rigid3d pose;
};

FrameScore ScoreFrame(const HypothesisSet& hyps, const FrameCheckOptions& options,
                      const MapState& state, int f) {
  FrameScore out;
  if (!state.frame_posed[f]) return out;
  const std::vector<PoseObservation> obs =
      FrameObservations(state, hyps, f, /*include_inactive=*/true);
  if (obs.empty()) return out;
  out.checked = true;
  const double inf = std::numeric_limits<double>::infinity();
  const double current = PoseCost(obs, state.rig_from_object[f], options.huber_px, inf);
  const auto [cost, pose] = BestAlternative(state, hyps, f, obs, options);
  if (!(cost < inf)) return out;
  out.pose = pose;
  if (cost < options.max_cost_ratio * current) {
    out.score = Score::kReplace;
    return out;
  }
  // Costs are sums over 4 corners per detection: compare RMS-like quantities.
  const double floor = 4.0 * obs.size() * options.ambiguous_floor_px * options.ambiguous_floor_px;
  const double factor = options.ambiguous_rms_factor * options.ambiguous_rms_factor;
  if (cost <= factor * std::max(current, floor)) out.score = Score::kAmbiguous;
  return out;
}

}  // namespace

FrameCheckSummary RecheckFramePoses(const HypothesisSet& hyps, const FrameCheckOptions& options,
                                    const std::vector<int64_t>* frame_t_ns, MapState* state) {
  FrameCheckSummary out;
  const int num_frames = static_cast<int>(state->frame_posed.size());
  std::vector<bool> ambiguous(num_frames, false), changed(num_frames, false);
  std::vector<Rigid3d> alternative(num_frames);
  // A frame's score reads only its own pose (and every mapped detection, active or not), so all
  // are scored from the state as it was, then applied in frame order.
  std::vector<FrameScore> scores(num_frames);
  const MapState& st = *state;
  ForEachIndex(num_frames, ResolveThreads(options.geometry_threads),
               [&](int f) { scores[f] = ScoreFrame(hyps, options, st, f); });
  for (int f = 0; f < num_frames; ++f) {
    out.frames_checked += scores[f].checked;
    if (scores[f].score == Score::kReplace) {
      Replace(hyps, f, scores[f].pose, state);
      changed[f] = true;
    } else if (scores[f].score == Score::kAmbiguous) {
      ambiguous[f] = true;
      alternative[f] = scores[f].pose;
    }
  }
  for (int f = 0; f < num_frames; ++f) {
    if (!ambiguous[f]) continue;
    if (!frame_t_ns || frame_t_ns->size() != ambiguous.size()) {
      ++out.frames_unresolved;
      continue;
    }
    const int64_t gap = options.max_neighbour_gap_ns;
    const double d_cur =
        NeighbourDistance(*state, ambiguous, *frame_t_ns, f, gap, state->rig_from_object[f]);
    const double d_alt = NeighbourDistance(*state, ambiguous, *frame_t_ns, f, gap, alternative[f]);
    if (d_cur < 0.0) {
      ++out.frames_unresolved;
      continue;
    }
    if (d_alt < d_cur) {
      Replace(hyps, f, alternative[f], state);
      changed[f] = true;
      ++out.frames_ambiguous;
    }
  }
  for (int f = 0; f < num_frames; ++f)
    if (changed[f]) out.frames_changed.push_back(f);
  return out;
}

}  // namespace mct::mapping
