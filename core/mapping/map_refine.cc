// Candidates and evaluation observations are seeded samples (<= kCandidates, <= kEvalObs) so the
// cost stays linear in the number of detections.
#include "core/mapping/map_refine.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

#include "core/geometry/calibration.h"
#include "core/mapping/frame_poses.h"
#include "core/mapping/parallel.h"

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

// One marker's or camera's resection: its observations and IPPE-derived candidate poses, and the
// samples of both drawn for it (in the serial order of the items, before any is solved).
struct Resection {
  std::vector<PoseObservation> obs;
  std::vector<Rigid3d> candidates;
  std::vector<int> eval_sample, candidate_sample;
  void DrawSamples(std::mt19937_64& rng) {
    eval_sample = Sample(static_cast<int>(obs.size()), kEvalObs, rng);
    candidate_sample = Sample(static_cast<int>(candidates.size()), kCandidates, rng);
  }
};

// Picks the best of the sampled candidates (plus `current`) on the sampled obs, then refines on
// all.
Rigid3d Resect(const Resection& r, const Rigid3d& current, double delta) {
  std::vector<PoseObservation> eval;
  for (int i : r.eval_sample) eval.push_back(r.obs[i]);
  double best = PoseCost(eval, current, delta, std::numeric_limits<double>::max());
  Rigid3d best_pose = current;
  for (int i : r.candidate_sample) {
    const double c = PoseCost(eval, r.candidates[i], delta, best);
    if (c < best) {
      best = c;
      best_pose = r.candidates[i];
    }
  }
  return RefinePose(r.obs, best_pose, delta, kIterations);
}

bool Usable(const MapState& s, const Detection& d, size_t k) {
  return s.detection_active[k] && s.frame_posed[d.frame] && DetectionMapped(s, d);
}

// Each item's samples are drawn in item order, as one serial loop drawing and solving item by
// item would, then the items (independent given the frame poses) are solved on `threads`.
void SolveResections(std::vector<Resection>* items, std::vector<Rigid3d*> poses, double delta,
                     std::mt19937_64& rng, int threads) {
  for (Resection& r : *items)
    if (!r.obs.empty()) r.DrawSamples(rng);
  ForEachIndex(
      static_cast<int>(items->size()), threads,
      [&](int i) {
        const Resection& r = (*items)[i];
        if (!r.obs.empty()) *poses[i] = Resect(r, *poses[i], delta);
      },
      /*chunk=*/1);
}

void RefineMarkers(const HypothesisSet& hyps, int reference_marker, double delta,
                   std::mt19937_64& rng, int threads, MapState* state) {
  std::map<int, int> index;  // marker id -> item
  std::vector<Rigid3d*> poses;
  for (auto& [id, object_from_marker] : state->object_from_marker) {
    if (id == reference_marker) continue;
    index[id] = static_cast<int>(poses.size());
    poses.push_back(&object_from_marker);
  }
  std::vector<Resection> items(poses.size());
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    const auto it = index.find(d.marker);
    if (it == index.end() || !Usable(*state, d, k)) continue;
    Resection& r = items[it->second];
    PoseObservation o;
    o.camera = &state->cameras[d.camera];
    o.camera_from_target = state->camera_from_rig[d.camera] * state->rig_from_object[d.frame];
    o.R_ct = o.camera_from_target.rotation.toRotationMatrix();
    o.points = MarkerCorners(d.side);
    o.observed = &d.corners;
    r.obs.push_back(o);
    const Rigid3d object_from_camera = o.camera_from_target.Inverse();
    for (int h = 0; h < d.num_hypotheses; ++h)
      r.candidates.push_back(object_from_camera * d.camera_from_marker[h]);
  }
  SolveResections(&items, poses, delta, rng, threads);
}

void RefineCameras(const HypothesisSet& hyps, int reference_camera, double delta,
                   std::mt19937_64& rng, int threads, MapState* state) {
  const int num_cameras = static_cast<int>(state->cameras.size());
  std::vector<Resection> items(num_cameras);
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
    items[d.camera].obs.push_back(o);
    const Rigid3d marker_from_rig = rig_from_marker.Inverse();
    for (int h = 0; h < d.num_hypotheses; ++h)
      items[d.camera].candidates.push_back(d.camera_from_marker[h] * marker_from_rig);
  }
  std::vector<Rigid3d*> poses;
  for (int c = 0; c < num_cameras; ++c) poses.push_back(&state->camera_from_rig[c]);
  SolveResections(&items, poses, delta, rng, threads);
}

}  // namespace

void RefineMapByResection(const HypothesisSet& hyps, int reference_camera, int reference_marker,
                          const MapperOptions& options, MapState* state) {
  std::mt19937_64 rng(options.seed ^ 0x5EC7105ull);
  std::map<std::string, int> ignored;  // frames were counted by the first InitFramePoses
  const int threads = ResolveThreads(options.geometry_threads);
  RefineMarkers(hyps, reference_marker, options.huber_px, rng, threads, state);
  RefineCameras(hyps, reference_camera, options.huber_px, rng, threads, state);
  InitFramePoses(hyps, options.huber_px, state, &ignored, threads);
}

}  // namespace mct::mapping
