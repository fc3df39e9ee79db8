// LM for eq. 26. The cost model around x is C + 2 g^T dx + dx^T H dx (cost = sum rho), so with
// (H + D) dx = -g the predicted decrease is dx^T H dx + 2 dx^T D dx > 0.
#include "core/tracking/pose_solver.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include <Eigen/Cholesky>

namespace mct {
namespace {

bool StepIsSmall(const Vector6d& dx, const TrackerOptions& o) {
  return dx.head<3>().norm() < o.rotation_tolerance_rad &&
         dx.tail<3>().norm() < o.translation_tolerance_m;
}

// Newton-decrement test on the undamped Gauss-Newton step from the current point: converged if
// it is below the absolute tolerances or below step_tolerance_sigma standard deviations
// (dx^T H dx <= eps^2 sigma^2, sigma^2 = cost / (2N - 6)). Saves the evaluation of a last step
// that would not change the pose.
bool GaussNewtonStepIsNegligible(const PoseEvaluation& e, const TrackerOptions& o) {
  const Eigen::LDLT<Matrix6d> ldlt(e.H);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
  const Vector6d dx = -ldlt.solve(e.g);
  if (!dx.allFinite()) return false;
  if (StepIsSmall(dx, o)) return true;
  const int dof = 2 * e.corners - 6;
  if (dof <= 0) return false;
  const double sigma2 = e.cost / dof;
  const double eps = o.step_tolerance_sigma;
  return dx.dot(e.H * dx) <= eps * eps * sigma2;
}

}  // namespace

void PoseWorkspace::Resize(size_t num_corners, size_t num_detections) {
  // Grow only: the contents are rewritten by every Jacobian pass.
  if (corner_D.size() < 6 * num_corners) corner_D.resize(6 * num_corners);
  if (trial_corner_D.size() < 6 * num_corners) trial_corner_D.resize(6 * num_corners);
  detection_sq.resize(num_detections);
  trial_detection_sq.resize(num_detections);
}

namespace {

// Bound of the relative change of the projection Jacobians D after a step dx: the corners move
// by at most |w| max_lever + |v|, relative to their depth.
double JacobianChange(const Vector6d& dx, const PoseEvaluation& lin) {
  return (dx.head<3>().norm() * lin.max_lever + dx.tail<3>().norm()) /
         std::max(lin.min_depth, 1e-3);
}

bool IsUsable(const PoseEvaluation& e) {
  return std::isfinite(e.cost) && e.H.allFinite() && e.g.allFinite();
}

// Once a step fails, damping restarts from at least this (the small initial damping suits the
// near-quadratic warm starts, not a start far from the minimum).
constexpr double kRejectedDampingFloor = 1e-4;

}  // namespace

bool SolvePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
               const std::vector<char>& active, const TrackerOptions& options,
               Rigid3d* rig_from_object, PoseSolveSummary* summary) {
  size_t detections = active.size();
  for (const PoseCorner& c : corners) detections = std::max<size_t>(detections, c.detection + 1);
  PoseWorkspace ws;
  ws.Resize(corners.size(), detections);
  return SolvePose(cameras, corners, active, options, rig_from_object, summary, &ws);
}

bool SolvePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
               const std::vector<char>& active, const TrackerOptions& options,
               Rigid3d* rig_from_object, PoseSolveSummary* summary, PoseWorkspace* ws) {
  assert(ws->corner_D.size() >= 6 * corners.size());
  *summary = PoseSolveSummary();
  Rigid3d x = *rig_from_object;
  PoseEvaluation cur, trial;  // cur.H: at the linearisation point; cur.g: at x
  // Full pass at x into the trial buffers, then swapped in as the current state.
  auto linearise_into = [&](const Rigid3d& at, PoseEvaluation* e) {
    std::fill(ws->trial_detection_sq.begin(), ws->trial_detection_sq.end(), 0.0);
    EvaluatePose(cameras, corners, active, at, options, true, e,
                 {ws->trial_detection_sq.data(), ws->trial_corner_D.data(), nullptr});
    ++summary->jacobian_passes;
  };
  auto commit = [&](bool relinearised) {
    std::swap(ws->detection_sq, ws->trial_detection_sq);
    if (relinearised) std::swap(ws->corner_D, ws->trial_corner_D);
  };
  linearise_into(x, &cur);
  if (!IsUsable(cur)) return false;
  commit(true);
  bool exact = true;         // cur.g is the exact gradient at x (x is the linearisation point)
  PoseEvaluation lin = cur;  // the linearisation point's pass (min_depth, max_lever)
  double moved = 0.0;        // JacobianChange accumulated since the linearisation
  double lambda = options.initial_damping;
  double nu = 2.0;
  for (int it = 0; it < options.max_iterations; ++it) {
    // With the chord gradient this is valid because moved <= max_jacobian_change (see below).
    if (GaussNewtonStepIsNegligible(cur, options)) {
      summary->converged = true;
      break;
    }
    ++summary->iterations;
    const double floor = 1e-12 * std::max(cur.H.diagonal().maxCoeff(), 1e-300);
    Matrix6d A = cur.H;
    for (int i = 0; i < 6; ++i) A(i, i) += lambda * std::max(cur.H(i, i), floor);
    const Vector6d dx = -A.ldlt().solve(cur.g);
    if (!dx.allFinite()) break;
    const Rigid3d x_new = ApplyPerturbation(x, dx);
    const double moved_new = moved + JacobianChange(dx, lin);
    const bool chord = moved_new <= options.max_jacobian_change;
    if (chord) {
      std::fill(ws->trial_detection_sq.begin(), ws->trial_detection_sq.end(), 0.0);
      trial.H = cur.H;
      EvaluatePoseChord(cameras, corners, active, x_new, options, &trial,
                        {ws->trial_detection_sq.data(), nullptr, ws->corner_D.data()});
      ++summary->chord_passes;
    } else {
      linearise_into(x_new, &trial);
    }
    const double actual = cur.cost - trial.cost;
    if (std::isfinite(trial.cost) && actual > 0.0 && (chord || IsUsable(trial))) {
      const double predicted = dx.dot(cur.H * dx) + 2.0 * dx.dot((A - cur.H) * dx);
      const double gain = predicted > 0.0 ? actual / predicted : 0.0;
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * gain - 1.0, 3));
      nu = 2.0;
      const double old_cost = cur.cost;
      x = x_new;
      cur = trial;
      commit(!chord);
      exact = !chord;
      if (chord) {
        moved = moved_new;
      } else {
        moved = 0.0;
        lin = cur;
      }
      if (StepIsSmall(dx, options) || actual <= options.function_tolerance * old_cost) {
        summary->converged = true;
        break;
      }
    } else {
      // Rejected: at the minimum already if even this damped step is negligible (judged with
      // the exact gradient: re-linearise first if the step came from a chord gradient).
      if (!exact) {
        linearise_into(x, &cur);
        if (!IsUsable(cur)) break;
        commit(true);
        exact = true;
        moved = 0.0;
        lin = cur;
        continue;
      }
      if (StepIsSmall(dx, options)) {
        summary->converged = true;
        break;
      }
      lambda = std::max(lambda * nu, kRejectedDampingFloor);
      nu *= 2.0;
      if (lambda > 1e16) break;
    }
  }
  if (!std::isfinite(cur.cost)) return false;
  *rig_from_object = x;
  summary->cost = cur.cost;
  summary->squared_error = cur.squared_error;
  summary->behind = cur.behind;
  summary->H = cur.H;
  return true;
}

std::optional<Matrix6d> PoseCovariance(const Matrix6d& H, double cost, int num_corners) {
  if (num_corners < 4 || !H.allFinite() || !std::isfinite(cost)) return std::nullopt;
  const Vector6d d = H.diagonal();
  if (!(d.minCoeff() > 0.0)) return std::nullopt;
  const Vector6d s = d.cwiseSqrt().cwiseInverse();
  const Matrix6d Hs = s.asDiagonal() * H * s.asDiagonal();  // unit diagonal: unit-free condition
  const Eigen::LLT<Matrix6d> llt(Hs);
  if (llt.info() != Eigen::Success) return std::nullopt;
  const Matrix6d Hs_inv = llt.solve(Matrix6d::Identity());
  if (!Hs_inv.allFinite() || !(Hs.norm() * Hs_inv.norm() < 1e10)) return std::nullopt;
  const double sigma2 = cost / (2.0 * num_corners - 6.0);
  const Matrix6d cov = sigma2 * (s.asDiagonal() * Hs_inv * s.asDiagonal());
  if (!cov.allFinite()) return std::nullopt;
  return Matrix6d(0.5 * (cov + cov.transpose()));
}

void DetectionRms(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  std::vector<double>* rms, std::vector<int>* counts) {
  std::fill(rms->begin(), rms->end(), 0.0);
  std::fill(counts->begin(), counts->end(), 0);
  const Eigen::Matrix3d R = rig_from_object.rotation.toRotationMatrix();
  Eigen::Vector2d r;
  for (const PoseCorner& c : corners) {
    if (!active.empty() && !active[c.detection]) continue;
    ++(*counts)[c.detection];
    if (CornerResidual(cameras[c.camera], R, rig_from_object.translation, c, &r, nullptr))
      (*rms)[c.detection] += r.squaredNorm();
    else
      (*rms)[c.detection] = std::numeric_limits<double>::infinity();
  }
  for (size_t d = 0; d < rms->size(); ++d)
    if ((*counts)[d] > 0) (*rms)[d] = std::sqrt((*rms)[d] / (*counts)[d]);
}

}  // namespace mct
