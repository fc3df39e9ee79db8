// Sampled medoid: each hypothesis maps the probes once (9 doubles), then every sampled candidate
// is compared with all of them. Ties go to the lower index so the result is reproducible.
#include "core/mapping/medoid.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

namespace mct::mapping {

std::array<Eigen::Vector3d, 3> ProbePoints(double scale) {
  return {Eigen::Vector3d(scale, 0, 0), Eigen::Vector3d(0, scale, 0), Eigen::Vector3d(0, 0, scale)};
}

MedoidResult SampledMedoid(const std::vector<Rigid3d>& hypotheses,
                           const std::array<Eigen::Vector3d, 3>& probes, int max_samples,
                           uint64_t seed) {
  MedoidResult out;
  const int s = static_cast<int>(hypotheses.size());
  out.count = s;
  if (s == 0) return out;
  std::vector<std::array<Eigen::Vector3d, 3>> mapped(s);
  for (int k = 0; k < s; ++k)
    for (int l = 0; l < 3; ++l) mapped[k][l] = hypotheses[k] * probes[l];

  std::vector<int> candidates(s);
  std::iota(candidates.begin(), candidates.end(), 0);
  if (s > max_samples) {
    // Partial Fisher-Yates with explicit modulo: std::uniform_int_distribution differs between
    // standard libraries, this does not.
    std::mt19937_64 rng(seed);
    for (int i = 0; i < max_samples; ++i) {
      const int j = i + static_cast<int>(rng() % static_cast<uint64_t>(s - i));
      std::swap(candidates[i], candidates[j]);
    }
    candidates.resize(max_samples);
    std::sort(candidates.begin(), candidates.end());
  }
  double best = std::numeric_limits<double>::infinity();
  for (int c : candidates) {
    double d = 0.0;
    const auto& pc = mapped[c];
    for (int k = 0; k < s && d < best; ++k)
      for (int l = 0; l < 3; ++l) d += (pc[l] - mapped[k][l]).norm();
    if (d < best) {
      best = d;
      out.index = c;
    }
  }
  out.distance_sum = best;
  return out;
}

double EdgeWeight(double distance_sum, int count, double tau_n) {
  if (count <= 0) return std::numeric_limits<double>::infinity();
  const double s = static_cast<double>(count);
  return distance_sum / s * std::max(1.0, tau_n / s);
}

}  // namespace mct::mapping
