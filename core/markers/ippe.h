// Planar pose of one square marker from its four corners: both IPPE solutions
// (cv::solvePnPGeneric, SOLVEPNP_IPPE_SQUARE) as camera_from_marker, with reprojection RMS in px
// through the full camera model and the ambiguity ratio of the paper's eq. 8 (worse / better).
#pragma once

#include <array>
#include <optional>

#include <Eigen/Core>

#include "core/geometry/camera.h"
#include "core/geometry/rigid.h"

namespace mct {

struct MarkerPoseHypotheses {
  std::array<Rigid3d, 2> camera_from_marker;  // [0] has the lower reprojection error
  std::array<double, 2> rms_px{0.0, 0.0};
  int num_solutions = 0;         // 1 or 2
  double ambiguity_ratio = 1.0;  // rms[1] / rms[0] in [1, inf); large = unambiguous
};

// nullopt if the corners cannot be undistorted or IPPE fails (degenerate quad).
std::optional<MarkerPoseHypotheses> SolveMarkerPose(const Camera& camera,
                                                    const std::array<Eigen::Vector2d, 4>& corners,
                                                    double side);

}  // namespace mct
