// Optimal pair-wise transform (paper eq. 14-15) and graph edge weight (eq. 16).
// d(C) = sum_k sum_l |C v_l - C_k v_l| over all s hypotheses C_k and 3 probe points v_l;
// the medoid is argmin d over a seeded sample of min(s, samples) candidates: O(s * samples).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/rigid.h"

namespace mct::mapping {

struct MedoidResult {
  int index = -1;             // into the hypothesis list; -1 when empty
  double distance_sum = 0.0;  // d(C~) over ALL s hypotheses
  int count = 0;              // s
};

// Probe points (scale, 0, 0), (0, scale, 0), (0, 0, scale): scale should be the size of the
// problem (marker side for marker pairs, ~1 m for camera pairs) so that rotation and translation
// disagreements are weighed as the displacement they cause where the data are.
std::array<Eigen::Vector3d, 3> ProbePoints(double scale);

MedoidResult SampledMedoid(const std::vector<Rigid3d>& hypotheses,
                           const std::array<Eigen::Vector3d, 3>& probes, int max_samples,
                           uint64_t seed);

// Eq. 16: e = d(C~) / s * max(1, tau_n / s).
double EdgeWeight(double distance_sum, int count, double tau_n);

}  // namespace mct::mapping
