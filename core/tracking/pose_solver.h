// Levenberg-Marquardt on the 6 parameters of rig_from_object (eq. 26) with analytic Jacobians and
// IRLS robust weights; damping on diag(J^T W J) (Marquardt), Nielsen's gain-ratio update. Trial
// points are evaluated with a chord pass (cost + gradient with the last Jacobian); the Jacobian is
// recomputed only where the chord test cannot declare convergence (see SolvePose).
// Covariance = sigma^2 (J^T W J)^-1, sigma^2 = cost / (2N - 6), order [w, v] of pose_problem.h.
#pragma once

#include <optional>
#include <vector>

#include "core/tracking/pose_problem.h"

namespace mct {

struct PoseSolveSummary {
  bool converged = false;
  int iterations = 0;             // LM steps tried (accepted + rejected)
  int jacobian_passes = 0;        // full evaluations (residuals + Jacobians + J^T W J)
  int chord_passes = 0;           // residual + chord-gradient evaluations
  double cost = 0.0;              // robust cost at the solution
  double squared_error = 0.0;     // sum |r|^2 at the solution (corners in front of the cameras)
  int behind = 0;                 // corners behind their camera at the solution
  Matrix6d H = Matrix6d::Zero();  // J^T W J at the solution
};

// Preallocated buffers of SolvePose; Resize() allocates only when a size grows.
struct PoseWorkspace {
  std::vector<double> corner_D;            // 6 per corner, duv/dp_c of the linearisation
  std::vector<double> trial_corner_D;      // same at a trial point
  std::vector<double> detection_sq;        // per detection sum |r|^2 at the solution
  std::vector<double> trial_detection_sq;  // same at the trial point
  void Resize(size_t num_corners, size_t num_detections);
};

// Refines *rig_from_object in place. False (pose unchanged) if the start is not finite or no
// step could be computed; converged = false if max_iterations ran out first.
bool SolvePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
               const std::vector<char>& active, const TrackerOptions& options,
               Rigid3d* rig_from_object, PoseSolveSummary* summary);
// Same without heap allocation once the workspace is sized: ws->Resize(corners.size(), number of
// detections) first. On success ws->detection_sq holds the per-detection sum |r|^2 at the
// solution (+inf for a detection with a corner behind its camera, 0 for inactive ones).
//
// Convergence: the undamped Gauss-Newton step from the current point is below the step
// tolerances or step_tolerance_sigma (Mahalanobis) -- with the exact gradient after a Jacobian
// pass, or with the chord gradient when the pose moved by less than max_jacobian_change since
// the linearisation (the chord fixed point then differs from the exact one by about
// max_jacobian_change x the step tolerance); or an accepted step decreased the cost by less than
// function_tolerance.
bool SolvePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
               const std::vector<char>& active, const TrackerOptions& options,
               Rigid3d* rig_from_object, PoseSolveSummary* summary, PoseWorkspace* ws);

// sigma^2 H^-1 with sigma^2 = cost / (2 num_corners - 6); nullopt if fewer than 4 corners, H is
// not positive definite or rank deficient (Frobenius condition number of the Jacobi-scaled H,
// which bounds the 2-norm one from above within a factor 6, above 1e10) or the result is not
// finite.
std::optional<Matrix6d> PoseCovariance(const Matrix6d& H, double cost, int num_corners);

// Corner RMS (px) per detection at the pose; +inf for a detection with a corner behind its
// camera, 0 for inactive or empty detections. rms must have one entry per detection.
void DetectionRms(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  std::vector<double>* rms, std::vector<int>* counts);

}  // namespace mct
