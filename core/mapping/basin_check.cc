// CheckBasins and the single-marker fit it shares with the certificate's noise estimate.
#include "core/mapping/basin_check.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/geometry/calibration.h"
#include "core/mapping/parallel.h"

namespace mct::mapping {
namespace {

constexpr int kMaxFits = 2;  // IPPE's two solutions per detection

// Sum of squared corner residuals of a marker of side `side` at camera_from_marker; +inf if a
// corner does not project.
double MarkerSquaredError(const Camera& cam, const std::array<Eigen::Vector3d, 4>& corners,
                          const std::array<Eigen::Vector2d, 4>& observed, const Rigid3d& pose,
                          Eigen::Matrix<double, 8, 1>* r) {
  for (int l = 0; l < 4; ++l) {
    Eigen::Vector2d uv;
    if (!Project(cam, pose * corners[l], &uv)) return std::numeric_limits<double>::infinity();
    r->segment<2>(2 * l) = uv - observed[l];
  }
  return r->squaredNorm();
}

}  // namespace

double FitMarkerAlone(const Camera& cam, const Detection& d, Rigid3d pose) {
  const auto corners = MarkerCorners(d.side);
  Eigen::Matrix<double, 8, 1> r, rn;
  double cost = MarkerSquaredError(cam, corners, d.corners, pose, &r);
  double lambda = 1e-3;
  for (int it = 0; it < 50 && std::isfinite(cost); ++it) {
    Eigen::Matrix<double, 8, 6> J;
    const double h[2] = {1e-7, 1e-7 * std::max(1.0, pose.translation.norm())};
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> e = Eigen::Matrix<double, 6, 1>::Zero();
      e[k] = h[k / 3];
      const Rigid3d dp = Rigid3d::FromAngleAxis(e.head<3>(), e.tail<3>());
      MarkerSquaredError(cam, corners, d.corners, dp * pose, &rn);
      J.col(k) = (rn - r) / h[k / 3];
    }
    const Eigen::Matrix<double, 6, 6> H = J.transpose() * J;
    const Eigen::Matrix<double, 6, 1> g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::Matrix<double, 6, 6> A = H;
      A.diagonal() += lambda * (H.diagonal().array() + 1e-12).matrix();
      const Eigen::Matrix<double, 6, 1> step = -A.ldlt().solve(g);
      if (!step.allFinite()) return cost;
      const Rigid3d next = Rigid3d::FromAngleAxis(step.head<3>(), step.tail<3>()) * pose;
      const double c = MarkerSquaredError(cam, corners, d.corners, next, &rn);
      if (c < cost) {
        const bool converged = cost - c <= 1e-12 * (1.0 + cost);
        pose = next, cost = c, r = rn, lambda = std::max(1e-9, lambda * 0.3), improved = true;
        if (converged) return cost;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;
  }
  return cost;
}

BasinCheckSummary CheckBasins(const HypothesisSet& hyps, const MapState& st,
                              const BasinCheckOptions& options, std::vector<double>* own_fits) {
  // Every stride-th detection (a fixed sample: the same on any thread count).
  const int all = static_cast<int>(hyps.detections.size());
  const int stride = std::max(1, (all + options.max_detections - 1) / options.max_detections);
  const int n = (all + stride - 1) / stride;
  const auto detection = [&](int k) -> const Detection& { return hyps.detections[k * stride]; };
  if (static_cast<int>(own_fits->size()) != kMaxFits * n) {
    own_fits->assign(kMaxFits * n, std::numeric_limits<double>::infinity());
    ForEachIndex(n, options.threads, [&](int k) {
      const Detection& d = detection(k);
      for (int h = 0; h < std::min(d.num_hypotheses, kMaxFits); ++h)
        (*own_fits)[kMaxFits * k + h] =
            FitMarkerAlone(st.cameras[d.camera], d, d.camera_from_marker[h]);
    });
  }
  // The corner noise from each detection's best own fit (reads a little low: a conservative
  // "decisive"): the median squared residual is 2 ln 2 sigma^2 per axis.
  std::vector<double> best;
  for (int k = 0; k < n; ++k) {
    const double* f = &(*own_fits)[kMaxFits * k];
    const double b = *std::min_element(f, f + kMaxFits);
    if (std::isfinite(b)) best.push_back(b);
  }
  BasinCheckSummary s;
  if (best.empty()) return s;
  std::nth_element(best.begin(), best.begin() + best.size() / 2, best.end());
  const double sigma2 = best[best.size() / 2] / (2.0 * std::log(2.0));
  const double decisive = options.decisive_log_ratio * 2.0 * sigma2;
  std::vector<signed char> vote(n, 2);  // 2: not judged; 0 neither; 1 for; -1 against
  ForEachIndex(n, options.threads, [&](int k) {
    const Detection& d = detection(k);
    if (!st.frame_posed[d.frame] || !DetectionMapped(st, d) || !st.camera_mapped[d.camera]) return;
    const Rigid3d start = st.camera_from_rig[d.camera] * st.rig_from_object[d.frame] *
                          st.object_from_marker.at(d.marker);
    const double sol = FitMarkerAlone(st.cameras[d.camera], d, start);
    if (!std::isfinite(sol)) return;
    // The other basin: the best own fit that did not reach the solution's minimum.
    double alt = std::numeric_limits<double>::infinity();
    for (int h = 0; h < kMaxFits; ++h) {
      const double f = (*own_fits)[kMaxFits * k + h];
      if (std::abs(f - sol) > options.same_minimum_fraction * sol + 1e-9) alt = std::min(alt, f);
    }
    vote[k] = 0;
    if (!std::isfinite(alt)) return;  // every own fit reached the solution's minimum
    if (alt - sol > decisive) vote[k] = 1;
    if (sol - alt > decisive) vote[k] = -1;
  });
  for (signed char v : vote) {
    if (v == 2) continue;
    ++s.detections;
    s.for_solution += v == 1;
    s.against_solution += v == -1;
  }
  return s;
}

}  // namespace mct::mapping
