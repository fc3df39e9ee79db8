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
// count too, and one frame alone already fixes the alignment. The start of the weighted fit.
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

// The change of item p under t in p's own frame: the position (of its origin, or of the point
// sight_m along its axis, as the item sees it now minus as it saw it, split along and lateral
// to its axis; for the origin that is the previous position mapped minus the current one) and
// the rotation (a rotation vector). q: that point in the current rig frame.
struct ItemChange {
  Eigen::Vector3d position, rotation, q;
  double along = 0.0, lateral = 0.0, roll = 0.0, tilt = 0.0;
};

ItemChange ChangeOf(const Pair& p, const Rigid3d& current_from_previous) {
  const Rigid3d moved = current_from_previous * p.previous;
  ItemChange c;
  const Eigen::Vector3d sight = p.tol.sight_m * p.tol.axis;
  c.q = p.current * sight;
  c.position = sight - moved.Inverse() * c.q;
  const Eigen::AngleAxisd r(p.current.rotation.conjugate() * moved.rotation);
  c.rotation = r.angle() * r.axis();
  c.roll = c.rotation.dot(p.tol.axis);
  c.tilt = (c.rotation - c.roll * p.tol.axis).norm();
  c.along = c.position.dot(p.tol.axis);
  c.lateral = (c.position - c.along * p.tol.axis).norm();
  return c;
}

// Normalised change of item p under t: the largest of lateral, along-axis and rotation change
// over its tolerance; <= 1 agrees.
double Change(const Pair& p, const Rigid3d& current_from_previous) {
  const ItemChange c = ChangeOf(p, current_from_previous);
  return std::max({c.lateral / p.tol.translation_m, std::abs(c.along) / p.tol.AlongAxis(),
                   std::abs(c.roll) / p.tol.rotation_rad, c.tilt / p.tol.Tilt()});
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Weighted least squares of the normalised changes of the items `use` (Gauss-Newton from Horn's
// fit, t updated to (exp(w), dt) * t): each item's depth along its axis weighs as little as its
// tolerance allows, so one camera's biased depth does not move the frame.
Rigid3d Fit(const std::vector<Pair>& pairs, const std::vector<size_t>& use, double lever) {
  if (use.size() == 1) return pairs[use[0]].current * pairs[use[0]].previous.Inverse();
  Rigid3d t = FitOnFrames(pairs, use, lever);
  using Matrix36 = Eigen::Matrix<double, 3, 6>;
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    for (size_t i : use) {
      const Pair& p = pairs[i];
      const ItemChange c = ChangeOf(p, t);
      const Eigen::Matrix3d to_item = p.current.rotation.conjugate().toRotationMatrix();
      const Eigen::Matrix3d to_moved = (t * p.previous).rotation.conjugate().toRotationMatrix();
      const Eigen::Vector3d& a = p.tol.axis;
      const Eigen::Matrix3d wt = (Eigen::Matrix3d::Identity() - a * a.transpose()) /
                                     (p.tol.translation_m * p.tol.translation_m) +
                                 a * a.transpose() / (p.tol.AlongAxis() * p.tol.AlongAxis());
      Matrix36 jt, jr = Matrix36::Zero();
      jt << -to_moved * Skew(c.q), to_moved;
      jr.leftCols<3>() = to_item;
      const Eigen::Matrix3d wr =
          a * a.transpose() / (p.tol.rotation_rad * p.tol.rotation_rad) +
          (Eigen::Matrix3d::Identity() - a * a.transpose()) / (p.tol.Tilt() * p.tol.Tilt());
      h += jt.transpose() * wt * jt + jr.transpose() * wr * jr;
      g += jt.transpose() * wt * c.position + jr.transpose() * wr * c.rotation;
    }
    const Eigen::Matrix<double, 6, 1> step = -h.ldlt().solve(g);
    if (!step.allFinite()) break;
    const Rigid3d turn = Rigid3d::FromAngleAxis(step.head<3>(), Eigen::Vector3d::Zero());
    t = Rigid3d((turn.rotation * t.rotation).normalized(),
                turn.rotation * t.translation + step.tail<3>());
    if (step.head<3>().norm() < 1e-12 && step.tail<3>().norm() < 1e-12) break;
  }
  return t;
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

// The best consensus among the items `among`: each item and each pair of items proposes an
// alignment, the best is refitted on its agreeing items until they no longer change.
Hypothesis Search(const std::vector<Pair>& pairs, const std::vector<size_t>& among, double lever,
                  int max_refits) {
  Hypothesis best;
  bool any = false;
  auto consider = [&](const Rigid3d& t) {
    Hypothesis h = Evaluate(pairs, among, t);
    if (!any || Better(h, best)) best = std::move(h);
    any = true;
  };
  for (size_t a = 0; a < among.size(); ++a) {
    consider(Fit(pairs, {among[a]}, lever));
    for (size_t b = a + 1; b < among.size(); ++b) consider(Fit(pairs, {among[a], among[b]}, lever));
  }
  auto refit = [&] {
    for (int r = 0; r < max_refits && !best.agreeing.empty(); ++r) {
      Hypothesis h = Evaluate(pairs, among, Fit(pairs, best.agreeing, lever));
      if (h.agreeing.empty()) break;  // the refit lost every item: keep the proposal
      const bool same = h.agreeing == best.agreeing;
      best = std::move(h);
      if (same) break;
    }
  };
  refit();
  // Grown by one item at a time: a proposal fitted on one or two items carries their errors, and
  // the set it gathers may leave out an item that a fit on the whole set would keep. Kept only
  // when the refitted set is larger (so this ends).
  for (bool grown = true; grown;) {
    grown = false;
    for (size_t i : among) {
      if (std::find(best.agreeing.begin(), best.agreeing.end(), i) != best.agreeing.end()) continue;
      std::vector<size_t> more = best.agreeing;
      more.push_back(i);
      const Hypothesis before = best;
      best = Evaluate(pairs, among, Fit(pairs, more, lever));
      refit();
      if (best.agreeing.size() > before.agreeing.size()) {
        grown = true;
        break;
      }
      best = before;
    }
  }
  return best;
}

}  // namespace

bool FrameAlignmentOptions::Check(std::string* why) const {
  auto ok = [](const FrameTolerance& t) {
    return std::isfinite(t.translation_m) && t.translation_m > 0.0 &&
           std::isfinite(t.rotation_rad) && t.rotation_rad > 0.0 && std::isfinite(t.along_axis_m) &&
           std::isfinite(t.tilt_rad) && t.tilt_rad >= 0.0 && std::isfinite(t.sight_m) &&
           t.sight_m >= 0.0 && t.along_axis_m >= 0.0 && t.axis.allFinite() &&
           std::abs(t.axis.norm() - 1.0) < 1e-6;
  };
  bool good = ok(tolerance) && max_refits >= 0;
  for (const auto& [id, t] : per_item) good = good && ok(t);
  if (!good && why)
    *why = "frame alignment: tolerances must be finite and > 0 (along the axis >= 0), axes unit";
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
    case Consensus::kMinority:
      return "minority";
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
    out.current_from_previous = Fit(pairs, chosen, out.lever_m);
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
    else if (2 * chosen.size() < pairs.size())
      out.consensus = Consensus::kMinority;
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
    const ItemChange change = ChangeOf(p, out.current_from_previous);
    c.aligned_translation_m =
        ((out.current_from_previous * p.previous).translation - p.current.translation).norm();
    c.aligned_rotation_rad = change.rotation.norm();
    c.aligned_roll_rad = std::abs(change.roll);
    c.aligned_tilt_rad = change.tilt;
    c.aligned_lateral_m = change.lateral;
    c.aligned_along_axis_m = -change.along;
    c.agrees = std::find(chosen.begin(), chosen.end(), i) != chosen.end();
    c.within = Change(p, out.current_from_previous) <= 1.0;
    out.items.push_back(c);
  }
  return out;
}

}  // namespace mct
