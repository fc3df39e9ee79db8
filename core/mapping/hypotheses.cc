// IPPE hypotheses per detection (eq. 9). Duplicated ids in one image are dropped: which of the
// two is the real marker cannot be told, and either could poison the pair-wise transforms.
#include "core/mapping/hypotheses.h"

#include <algorithm>
#include <optional>

#include "core/mapping/parallel.h"
#include "core/markers/ippe.h"

namespace mct::mapping {
namespace {

bool CornersFinite(const std::array<Eigen::Vector2d, 4>& c) {
  for (const auto& p : c)
    if (!p.allFinite()) return false;
  return true;
}

using Solved = std::vector<std::vector<std::optional<MarkerPoseHypotheses>>>;  // [camera][obs]

// Frame fs's IPPE poses, each observation alone, in its camera's list order (solved for every
// observation the loop below may use; frames it refuses are left empty).
Solved SolveFrame(const DetectionSession& session, const FrameSet& fs) {
  Solved out;
  if (fs.cameras.size() > session.cameras.size()) return out;
  out.resize(fs.cameras.size());
  for (size_t c = 0; c < fs.cameras.size(); ++c)
    for (const MarkerObservation& o : fs.cameras[c]) {
      const double side = o.id < 0 ? 0.0 : session.MarkerSize(o.id);
      out[c].push_back(side > 0.0 && CornersFinite(o.corners)
                           ? SolveMarkerPose(session.cameras[c], o.corners, side)
                           : std::nullopt);
    }
  return out;
}

}  // namespace

Result<HypothesisSet> BuildHypotheses(const DetectionSession& session, double tau_e,
                                      std::map<std::string, int>* skipped, int threads) {
  std::vector<Solved> solved(session.frames.size());
  ForEachIndex(static_cast<int>(solved.size()), ResolveThreads(threads),
               [&](int f) { solved[f] = SolveFrame(session, session.frames[f]); });
  HypothesisSet out;
  const int num_cameras = static_cast<int>(session.cameras.size());
  out.frame_begin.reserve(session.frames.size() + 1);
  for (size_t f = 0; f < session.frames.size(); ++f) {
    out.frame_begin.push_back(static_cast<int>(out.detections.size()));
    const FrameSet& fs = session.frames[f];
    if (static_cast<int>(fs.cameras.size()) > num_cameras)
      return MakeError("frame " + std::to_string(fs.frame) + " has detections for " +
                       std::to_string(fs.cameras.size()) + " cameras but the session has " +
                       std::to_string(num_cameras));
    for (int c = 0; c < static_cast<int>(fs.cameras.size()); ++c) {
      std::vector<const MarkerObservation*> obs;
      for (const auto& o : fs.cameras[c]) obs.push_back(&o);
      std::stable_sort(obs.begin(), obs.end(), [](auto* a, auto* b) { return a->id < b->id; });
      for (size_t k = 0; k < obs.size(); ++k) {
        const MarkerObservation& o = *obs[k];
        const size_t listed = obs[k] - fs.cameras[c].data();  // its index in the camera's list
        const bool dup =
            (k > 0 && obs[k - 1]->id == o.id) || (k + 1 < obs.size() && obs[k + 1]->id == o.id);
        if (dup) {
          ++(*skipped)["detection: marker id seen twice in one image"];
          continue;
        }
        if (o.id < 0) {
          ++(*skipped)["detection: negative marker id"];
          continue;
        }
        if (!CornersFinite(o.corners)) {
          ++(*skipped)["detection: non-finite corners"];
          continue;
        }
        const double side = session.MarkerSize(o.id);
        if (!(side > 0.0))
          return MakeError("marker " + std::to_string(o.id) + " has no positive size");
        const std::optional<MarkerPoseHypotheses>& hyp = solved[f][c][listed];
        if (!hyp) {
          ++(*skipped)["detection: IPPE failed (degenerate or not undistortable)"];
          continue;
        }
        Detection d;
        d.frame = static_cast<int>(f);
        d.camera = c;
        d.marker = o.id;
        d.side = side;
        d.corners = o.corners;
        d.camera_from_marker = hyp->camera_from_marker;
        d.ambiguity_ratio = hyp->ambiguity_ratio;
        d.num_solutions = hyp->num_solutions;
        d.num_hypotheses = (hyp->num_solutions == 2 && hyp->ambiguity_ratio < tau_e) ? 2 : 1;
        out.detections.push_back(d);
        ++out.marker_detections[o.id];
      }
    }
  }
  out.frame_begin.push_back(static_cast<int>(out.detections.size()));
  return out;
}

Result<BuiltHypotheses> BuildHypotheses(const DetectionSession& session, double tau_e,
                                        int threads) {
  BuiltHypotheses out;
  out.tau_e = tau_e;
  auto set = BuildHypotheses(session, tau_e, &out.skipped, threads);
  if (!set.ok()) return set.error();
  out.set = std::move(*set);
  return out;
}

std::map<int, int> DropRareMarkers(int min_detections, HypothesisSet* hyps) {
  std::map<int, int> dropped;
  for (const auto& [id, n] : hyps->marker_detections)
    if (n < min_detections) dropped[id] = n;
  if (dropped.empty()) return dropped;
  std::vector<Detection> kept;
  std::vector<int> begin;
  for (size_t f = 0; f + 1 < hyps->frame_begin.size(); ++f) {
    begin.push_back(static_cast<int>(kept.size()));
    for (int k = hyps->frame_begin[f]; k < hyps->frame_begin[f + 1]; ++k)
      if (!dropped.count(hyps->detections[k].marker)) kept.push_back(hyps->detections[k]);
  }
  begin.push_back(static_cast<int>(kept.size()));
  hyps->detections = std::move(kept);
  hyps->frame_begin = std::move(begin);
  for (const auto& [id, n] : dropped) hyps->marker_detections.erase(id);
  return dropped;
}

}  // namespace mct::mapping
