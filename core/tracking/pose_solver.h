// Levenberg-Marquardt on the 6 parameters of rig_from_object (eq. 26) with analytic Jacobians and
// IRLS robust weights; damping on diag(J^T W J) (Marquardt), Nielsen's gain-ratio update.
// Covariance = sigma^2 (J^T W J)^-1, sigma^2 = cost / (2N - 6), order [w, v] of pose_problem.h.
#pragma once

#include <optional>
#include <vector>

#include "core/tracking/pose_problem.h"

namespace mct {

struct PoseSolveSummary {
  bool converged = false;
  int iterations = 0;             // LM steps tried (accepted + rejected)
  double cost = 0.0;              // robust cost at the solution
  double squared_error = 0.0;     // sum |r|^2 at the solution (corners in front of the cameras)
  int behind = 0;                 // corners behind their camera at the solution
  Matrix6d H = Matrix6d::Zero();  // J^T W J at the solution
};

// Refines *rig_from_object in place. False (pose unchanged) if the start is not finite or no
// step could be computed; converged = false if max_iterations ran out first.
bool SolvePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
               const std::vector<char>& active, const TrackerOptions& options,
               Rigid3d* rig_from_object, PoseSolveSummary* summary);

// sigma^2 H^-1 with sigma^2 = cost / (2 num_corners - 6); nullopt if fewer than 4 corners, H is
// rank deficient (condition of the Jacobi-scaled H above 1e10) or the result is not finite.
std::optional<Matrix6d> PoseCovariance(const Matrix6d& H, double cost, int num_corners);

// Corner RMS (px) per detection at the pose; +inf for a detection with a corner behind its
// camera, 0 for inactive or empty detections. rms must have one entry per detection.
void DetectionRms(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  std::vector<double>* rms, std::vector<int>* counts);

}  // namespace mct
