#include "core/geometry/frame_alignment.h"

#include <algorithm>
#include <cmath>

#include "core/geometry/horn.h"

namespace mct {
namespace {

struct Pair {
  std::string id;
  Rigid3d previous, current;
  FrameTolerance tol;
};

double Lever(const std::vector<Pair>& pairs) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pairs) mean += p.current.translation;
  mean /= static_cast<double>(pairs.size());
  double sum2 = 0.0;
  for (const auto& p : pairs) sum2 += (p.current.translation - mean).squaredNorm();
  const double l = std::sqrt(sum2 / pairs.size());
  return l > 1e-6 ? l : 1.0;
}

// Horn on each frame's origin and the tips of its axes (scaled by the lever): the orientations
// count too, and one frame alone already fixes the alignment.
Rigid3d FitOnFrames(const std::vector<Pair>& pairs, const std::vector<size_t>& use, double lever) {
  std::vector<Eigen::Vector3d> a, b;
  for (size_t i : use) {
    const Pair& p = pairs[i];
    a.push_back(p.previous.translation);
    b.push_back(p.current.translation);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = lever * Eigen::Vector3d::Unit(k);
      a.push_back(p.previous * axis);
      b.push_back(p.current * axis);
    }
  }
  auto fit = AlignPoints(a, b);
  return fit ? fit->b_from_a : pairs[use.front()].current * pairs[use.front()].previous.Inverse();
}

// Normalised change of item p under t: max(dt / tol_t, dr / tol_r); <= 1 agrees.
double Change(const Pair& p, const Rigid3d& current_from_previous) {
  const Rigid3d moved = current_from_previous * p.previous;
  return std::max((moved.translation - p.current.translation).norm() / p.tol.translation_m,
                  RotationAngleBetween(moved, p.current) / p.tol.rotation_rad);
}

struct Hypothesis {
  Rigid3d t;
  std::vector<size_t> agreeing;
  double score = 0.0;  // sum of normalised changes of the agreeing items
};

Hypothesis Evaluate(const std::vector<Pair>& pairs, const std::vector<size_t>& among,
                    const Rigid3d& t) {
  Hypothesis h;
  h.t = t;
  for (size_t i : among) {
    const double c = Change(pairs[i], t);
    if (c <= 1.0) {
      h.agreeing.push_back(i);
      h.score += c;
    }
  }
  return h;
}

bool Better(const Hypothesis& a, const Hypothesis& b) {
  return a.agreeing.size() > b.agreeing.size() ||
         (a.agreeing.size() == b.agreeing.size() && a.score < b.score);
}

// The best consensus among the items `among`: each proposes an alignment, the best is refitted
// on its agreeing items until they no longer change.
Hypothesis Search(const std::vector<Pair>& pairs, const std::vector<size_t>& among, double lever,
                  int max_refits) {
  Hypothesis best;
  for (size_t a : among) {
    Hypothesis h = Evaluate(pairs, among, pairs[a].current * pairs[a].previous.Inverse());
    if (best.agreeing.empty() || Better(h, best)) best = std::move(h);
  }
  for (int r = 0; r < max_refits && !best.agreeing.empty(); ++r) {
    Hypothesis h = Evaluate(pairs, among, FitOnFrames(pairs, best.agreeing, lever));
    if (h.agreeing.empty()) break;  // the refit lost every item: keep the proposal
    const bool same = h.agreeing == best.agreeing;
    best = std::move(h);
    if (same) break;
  }
  return best;
}

}  // namespace

bool FrameAlignmentOptions::Check(std::string* why) const {
  auto ok = [](const FrameTolerance& t) {
    return std::isfinite(t.translation_m) && t.translation_m > 0.0 &&
           std::isfinite(t.rotation_rad) && t.rotation_rad > 0.0;
  };
  bool good = ok(tolerance) && max_refits >= 0;
  for (const auto& [id, t] : per_item) good = good && ok(t);
  if (!good && why) *why = "frame alignment: tolerances must be finite and > 0";
  return good;
}

const char* ConsensusName(Consensus c) {
  switch (c) {
    case Consensus::kUnique:
      return "unique";
    case Consensus::kSingle:
      return "single";
    case Consensus::kAmbiguous:
      return "ambiguous";
    case Consensus::kNone:
      return "none";
    case Consensus::kGiven:
      return "given";
    case Consensus::kEmpty:
      return "empty";
  }
  return "?";
}

FrameAlignment AlignFrames(const NamedPoses& previous, const NamedPoses& current,
                           const FrameAlignmentOptions& options) {
  FrameAlignment out;
  std::map<std::string, Rigid3d> prev(previous.begin(), previous.end());
  std::map<std::string, bool> in_current;
  std::vector<Pair> pairs;
  for (const auto& [id, pose] : current) {
    in_current[id] = true;
    auto it = prev.find(id);
    if (it == prev.end()) {
      out.only_current.push_back(id);
      continue;
    }
    auto tol = options.per_item.find(id);
    pairs.push_back(
        {id, it->second, pose, tol == options.per_item.end() ? options.tolerance : tol->second});
  }
  for (const auto& [id, pose] : previous)
    if (!in_current.count(id)) out.only_previous.push_back(id);
  if (pairs.empty()) return out;
  out.lever_m = Lever(pairs);

  std::vector<size_t> all(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) all[i] = i;
  std::vector<size_t> chosen;
  if (!options.align_on.empty()) {
    for (size_t i = 0; i < pairs.size(); ++i)
      if (std::find(options.align_on.begin(), options.align_on.end(), pairs[i].id) !=
          options.align_on.end())
        chosen.push_back(i);
    if (chosen.empty()) return out;  // kEmpty: none of the given ids is in both
    out.current_from_previous = FitOnFrames(pairs, chosen, out.lever_m);
    out.consensus = Consensus::kGiven;
  } else {
    const Hypothesis best = Search(pairs, all, out.lever_m, options.max_refits);
    chosen = best.agreeing;
    out.current_from_previous = best.t;
    std::vector<size_t> rest;
    for (size_t i : all)
      if (std::find(chosen.begin(), chosen.end(), i) == chosen.end()) rest.push_back(i);
    if (!rest.empty())
      out.rival =
          static_cast<int>(Search(pairs, rest, out.lever_m, options.max_refits).agreeing.size());
    if (pairs.size() == 1)
      out.consensus = Consensus::kSingle;
    else if (chosen.size() < 2)
      out.consensus = Consensus::kNone;
    else if (out.rival >= static_cast<int>(chosen.size()))
      out.consensus = Consensus::kAmbiguous;
    else
      out.consensus = Consensus::kUnique;
  }
  out.agreeing = static_cast<int>(chosen.size());

  for (size_t i = 0; i < pairs.size(); ++i) {
    const Pair& p = pairs[i];
    AlignedItem c;
    c.id = p.id;
    c.tolerance = p.tol;
    c.written_translation_m = (p.previous.translation - p.current.translation).norm();
    c.written_rotation_rad = RotationAngleBetween(p.previous, p.current);
    const Rigid3d moved = out.current_from_previous * p.previous;
    c.aligned_translation_m = (moved.translation - p.current.translation).norm();
    c.aligned_rotation_rad = RotationAngleBetween(moved, p.current);
    c.agrees = std::find(chosen.begin(), chosen.end(), i) != chosen.end();
    out.items.push_back(c);
  }
  return out;
}

}  // namespace mct
