// Horn's absolute orientation (closed form, via Eigen::umeyama): the rigid b_from_a minimising
// sum |b_i - b_from_a * a_i|^2, optionally with scale. Used to align estimates to ground truth.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/rigid.h"

namespace mct {

struct AlignmentSummary {
  Rigid3d b_from_a;
  double scale = 1.0;  // 1 unless with_scale
  double rms = 0.0;    // residual after alignment, same units as the points
  double mean_error = 0.0;
};

// Needs >= 3 non-collinear pairs; returns nullopt otherwise.
std::optional<AlignmentSummary> AlignPoints(const std::vector<Eigen::Vector3d>& a,
                                            const std::vector<Eigen::Vector3d>& b,
                                            bool with_scale = false);

}  // namespace mct
