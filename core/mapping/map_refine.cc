// Candidates and evaluation observations are seeded samples (<= kCandidates, <= kEvalObs) so the
// cost stays linear in the number of detections.
#include "core/mapping/map_refine.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

#include "core/geometry/calibration.h"
#include "core/mapping/frame_poses.h"

namespace mct::mapping {
namespace {

constexpr int kCandidates = 48;
constexpr int kEvalObs = 256;
constexpr int kIterations = 8;

// First n indices of a seeded partial shuffle of [0, size), sorted.
std::vector<int> Sample(int size, int n, std::mt19937_64& rng) {
  std::vector<int> idx(size);
  std::iota(idx.begin(), idx.end(), 0);
  if (size <= n) return idx;
  for (int i = 0; i < n; ++i)
    std::swap(idx[i], idx[i + static_cast<int>(rng() % static_cast<uint64_t>(size - i))]);
  idx.resize(n);
  std::sort(idx.begin(), idx.end());
  return idx;
}

// Picks the best of `candidates` (plus `current`) on a sample of obs, then refines on all.
Rigid3d Resect(const std::vector<PoseObservation>& obs, const std::vector<Rigid3d>& candidates,
               const Rigid3d& current, double delta, std::mt19937_64& rng) {
  std::vector<PoseObservation> eval;
  for (int i : Sample(static_cast<int>(obs.size()), kEvalObs, rng)) eval.push_back(obs[i]);
  double best = PoseCost(eval, current, delta, std::numeric_limits<double>::max());
  Rigid3d best_pose = current;
  for (int i : Sample(static_cast<int>(candidates.size()), kCandidates, rng)) {
    const double c = PoseCost(eval, candidates[i], delta, best);
    if (c < best) {
      best = c;
      best_pose = candidates[i];
    }
  }
  return RefinePose(obs, best_pose, delta, kIterations);
}

bool Usable(const MapState& s, const Detection& d, size_t k) {
  return s.detection_active[k] && s.frame_posed[d.frame] && DetectionMapped(s, d);
}

void RefineMarkers(const HypothesisSet& hyps, int reference_marker, double delta,
                   std::mt19937_64& rng, MapState* state) {
  for (auto& [id, object_from_marker] : state->object_from_marker) {
    if (id == reference_marker) continue;
    std::vector<PoseObservation> obs;
    std::vector<Rigid3d> candidates;
    for (size_t k = 0; k < hyps.detections.size(); ++k) {
      const Detection& d = hyps.detections[k];
      if (d.marker != id || !Usable(*state, d, k)) continue;
      PoseObservation o;
      o.camera = &state->cameras[d.camera];
      o.camera_from_target = state->camera_from_rig[d.camera] * state->rig_from_object[d.frame];
      o.R_ct = o.camera_from_target.rotation.toRotationMatrix();
      o.points = MarkerCorners(d.side);
      o.observed = &d.corners;
      obs.push_back(o);
      const Rigid3d object_from_camera = o.camera_from_target.Inverse();
      for (int h = 0; h < d.num_hypotheses; ++h)
        candidates.push_back(object_from_camera * d.camera_from_marker[h]);
    }
    if (!obs.empty()) object_from_marker = Resect(obs, candidates, object_from_marker, delta, rng);
  }
}

void RefineCameras(const HypothesisSet& hyps, int reference_camera, double delta,
                   std::mt19937_64& rng, MapState* state) {
  const int num_cameras = static_cast<int>(state->cameras.size());
  std::vector<std::vector<PoseObservation>> obs(num_cameras);
  std::vector<std::vector<Rigid3d>> candidates(num_cameras);
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (d.camera == reference_camera || !Usable(*state, d, k)) continue;
    const Rigid3d rig_from_marker =
        state->rig_from_object[d.frame] * state->object_from_marker.at(d.marker);
    PoseObservation o;
    o.camera = &state->cameras[d.camera];
    o.camera_from_target = Rigid3d();
    o.R_ct = Eigen::Matrix3d::Identity();
    const auto corners = MarkerCorners(d.side);
    for (int l = 0; l < 4; ++l) o.points[l] = rig_from_marker * corners[l];
    o.observed = &d.corners;
    obs[d.camera].push_back(o);
    const Rigid3d marker_from_rig = rig_from_marker.Inverse();
    for (int h = 0; h < d.num_hypotheses; ++h)
      candidates[d.camera].push_back(d.camera_from_marker[h] * marker_from_rig);
  }
  for (int c = 0; c < num_cameras; ++c)
    if (!obs[c].empty())
      state->camera_from_rig[c] =
          Resect(obs[c], candidates[c], state->camera_from_rig[c], delta, rng);
}

}  // namespace

void RefineMapByResection(const HypothesisSet& hyps, int reference_camera, int reference_marker,
                          const MapperOptions& options, MapState* state) {
  std::mt19937_64 rng(options.seed ^ 0x5EC7105ull);
  std::map<std::string, int> ignored;  // frames were counted by the first InitFramePoses
  RefineMarkers(hyps, reference_marker, options.huber_px, rng, state);
  RefineCameras(hyps, reference_camera, options.huber_px, rng, state);
  InitFramePoses(hyps, options.huber_px, state, &ignored);
}

}  // namespace mct::mapping
