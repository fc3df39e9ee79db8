// Diagnosis for bench_imaging's "markers" sweep (MCT_DIAG_STEEP=1): the edge-line estimator's
// last pass re-run from a detected marker's corners, and each side's per-sample error against the
// true side split into the estimator's stages (docs/benchmarks.md, "What shrinks the steep
// markers with a blur model"). Bench-only: it reaches into edge_internal.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/geometry/camera.h"
#include "core/markers/edge_model.h"
#include "core/markers/edge_refine.h"

namespace mct::bench {

// Per side, px, + = inwards (as the dump's offset). error = model + threshold + blur; the
// side's offset from the re-run's corners = error + fit.
struct SideSplit {
  bool valid = false;  // the marker had the blur model (not fitted) in the last pass
  double rerun = NAN;  // the re-run's side offset
  double sigma = 0.0, tau_hat = NAN, tau_meas = NAN, tau_true = NAN;
  double error = NAN;      // mean over the line's samples of the final points' offset
  double model = NAN;      // the actual crossing of thr against the model's (true blur, its level)
  double threshold = NAN;  // the model's crossing of thr's true level against of the model's level
  double blur = NAN;       // the model's offsets with the true blur against the estimated blur's
  double fit = NAN;        // the corners' offset against the samples' mean
  // The error (as `error`) had the estimator's offsets come from a model variant at the estimated
  // blur, at that model's own symmetric level: 0 default (= error), 1 + adjacent quiet zones,
  // 2 bit rows 1-3 / columns +-2, 3 both; 4 = 3 at the threshold's true level; 5 = 0 at the
  // threshold's true level; 6 = 0 at its level over the samples the measured one used; 7 = 0
  // with the blur from all four sides' clean samples; 8 = 0 with the blur from the clear samples.
  std::array<double, 9> variant{NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
  double sigma_all = 0.0, sigma_clear = 0.0;  // variants 7 and 8's blur
  int used = 0;
};

inline std::array<SideSplit, 4> SplitSides(const cv::Mat& gray, const Camera* camera,
                                           const MarkerBits& bits, const EdgeLineOptions& o,
                                           const std::array<Eigen::Vector2d, 4>& start,
                                           const std::array<Eigen::Vector2d, 4>& truth,
                                           double black, double white, double sigma_true) {
  using namespace edge_internal;
  std::array<SideSplit, 4> out;
  EdgeLineScratch sc;
  sc.Reserve(o);
  std::array<Eigen::Vector2d, 4> c = start;
  if (!RefineCornersEdgeLines(gray, camera, &bits, o, &sc, &c)) return out;
  const Eigen::Vector2d centre = 0.25 * (truth[0] + truth[1] + truth[2] + truth[3]);
  std::array<Eigen::Vector2d, 4> tn;  // true sides' inward normals
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d d = truth[(i + 1) % 4] - truth[i];
    tn[i] = Eigen::Vector2d(d.y(), -d.x()).normalized();
    if (tn[i].dot(centre - truth[i]) < 0) tn[i] = -tn[i];
    out[i].rerun = 0.5 * (tn[i].dot(c[i] - truth[i]) + tn[i].dot(c[(i + 1) % 4] - truth[i]));
  }
  const size_t ns = sc.samples.size();
  const bool model = !sc.last_fitted && sc.offsets.size() == ns && ns > 0;
  if (!model) return out;
  const int m = 2 * static_cast<int>(std::lround(o.search_half_width_px / o.profile_step_px)) + 1;
  const double step = o.profile_step_px, s0 = -0.5 * (m - 1) * step;
  const int half = (m - 1) / 2;
  const int window =
      o.iterations == 1 ? half : std::min(half, static_cast<int>(std::ceil(1.25 / step)));
  const std::vector<double> hat = sc.offsets;
  const double tau_hat = sc.model_tau, sigma_hat = sc.last_sigma;
  const std::array<float, 4> thr = sc.last_threshold;
  const std::array<Eigen::Vector2d, 4> q = sc.last_quad;
  // Per sample: the raw crossing (nan: none), the true edge, the point's weight in the line fit.
  std::vector<double> raw(ns, NAN), edge(ns, NAN), weight(ns, 0.0);
  size_t j = 0;
  for (int side = 0; side < 4; ++side)
    for (size_t k = 0; k < ns; ++k) {
      const EdgeSample& e = sc.samples[k];
      if (e.side != side) continue;
      double pos = 0.0;
      if (!LocateHalfLevel(sc.profiles.data() + k * m, half - window, half + window, thr[side],
                           &pos))
        continue;
      const double s = s0 + pos * step;
      Eigen::Vector2d p = e.base + (s - hat[k]) * e.normal;
      if (camera && !Unproject(*camera, p, &p)) continue;
      raw[k] = s;
      // base + t n on the true line: tn . (base + t n - truth) = 0, with tn inward.
      edge[k] = tn[side].dot(truth[side] - e.base) / tn[side].dot(e.normal);
      weight[k] = j < sc.weights.size() ? sc.weights[j] : 0.0;
      ++j;
    }
  if (j != sc.weights.size()) return out;  // the points are not the estimator's
  // Model variants at the estimated blur (cells and adjacent quiet zones per sample).
  const Eigen::Matrix3d H = SquareToQuad(q);
  const unsigned wide_mask = WideSides(q);
  const double W = o.symmetric_level_px;
  std::array<std::vector<double>, 9> shift;
  const std::vector<double> use = sc.threshold_use;
  const bool clear_used = use.size() == ns;
  for (int v = 0; v < 4; ++v) {
    const bool adj_on = v & 1, wide_cells = v & 2;
    std::vector<std::array<EdgeModelCell, 16>> cells(ns);
    std::vector<int> count(ns);
    std::vector<std::array<double, 4>> adj(ns);
    std::vector<float> levels, clear_levels;
    for (size_t k = 0; k < ns; ++k) {
      const EdgeSample& e = sc.samples[k];
      const Eigen::Vector2d& a = q[e.side];
      const Eigen::Vector2d ab = q[(e.side + 1) % 4] - a;
      const double u = (e.base - a).dot(ab) / ab.squaredNorm();
      count[k] = NearbyWhiteCells(bits, H, e, u, sigma_hat, cells[k].data(), wide_cells ? 3 : 2,
                                  wide_cells ? 2 : 1, wide_cells ? 16 : kMaxEdgeModelCells);
      AdjacentMargins(q, e, adj[k].data());
      if (!adj_on) adj[k] = {2.0 * kNoAdjacent, 0.0, 2.0 * kNoAdjacent, 0.0};
      if (!e.clean || !(wide_mask >> e.side & 1u)) continue;
      double d;
      if (v == 0 && clear_used && use[k] > 0.0)
        clear_levels.push_back(static_cast<float>(
            0.5 * (ModelProfile(cells[k].data(), count[k], sigma_hat, -W, &d, adj[k].data()) +
                   ModelProfile(cells[k].data(), count[k], sigma_hat, W, &d, adj[k].data()))));
      levels.push_back(static_cast<float>(
          0.5 * (ModelProfile(cells[k].data(), count[k], sigma_hat, -W, &d, adj[k].data()) +
                 ModelProfile(cells[k].data(), count[k], sigma_hat, W, &d, adj[k].data()))));
    }
    const double tau = levels.size() >= 3 ? Median(levels) : 0.5;
    const double tau_clear = clear_levels.size() >= 3 ? Median(clear_levels) : tau;
    for (int pass = 0; pass < (v == 0 ? 3 : (v == 3 ? 2 : 1)); ++pass) {
      std::vector<double>& out_shift = shift[pass == 0 ? v : (v == 3 ? 4 : 4 + pass)];
      out_shift.assign(ns, 0.0);
      for (size_t k = 0; k < ns; ++k) {
        const double t_meas = (thr[sc.samples[k].side] - black) / (white - black);
        const double t = pass == 0 ? tau : (pass == 1 ? t_meas : tau_clear);
        out_shift[k] =
            std::clamp(ModelCrossing(cells[k].data(), count[k], sigma_hat, t, adj[k].data()),
                       -o.max_bit_lift_px, o.max_bit_lift_px);
      }
    }
  }
  // The estimator's model and level at another blur estimate (its threshold unchanged).
  EdgeLineScratch alt = sc;
  const double sigma_all = EstimateSigma(alt, 0xFu, m, step);
  for (size_t k = 0; k < ns; ++k)
    alt.samples[k].clean = sc.samples[k].clean && clear_used && use[k] > 0.0;
  const double sigma_clear = EstimateSigma(alt, wide_mask, m, step, 3);
  for (int v = 7; v < 9; ++v) {
    alt = sc;
    const double sg = v == 7 ? sigma_all : sigma_clear;
    shift[v] = hat;
    if (sg > 0.0 && ModelOffsets(bits, q, wide_mask, o, sg, &alt)) shift[v] = alt.offsets;
  }
  // The model with the true blur: its own symmetric level, then at thr's true level.
  const unsigned wide = WideSides(q);
  if (!ModelOffsets(bits, q, wide, o, sigma_true, &sc)) return out;
  const double tau_true = sc.model_tau;
  const std::vector<double> at_true = sc.offsets;
  for (int side = 0; side < 4; ++side) {
    SideSplit& r = out[side];
    const double tau_meas = (thr[side] - black) / (white - black);
    ModelOffsetsAt(tau_meas, o, sigma_true, &sc);
    double w = 0, err = 0, mod = 0, th = 0, bl = 0;
    std::array<double, 9> var{};
    for (size_t k = 0; k < ns; ++k) {
      if (sc.samples[k].side != side || !(weight[k] > 0.0)) continue;
      // Outward errors of the point (raw - hat - edge) = model + threshold + blur.
      err += raw[k] - hat[k] - edge[k];
      mod += raw[k] - edge[k] - sc.offsets[k];
      th += sc.offsets[k] - at_true[k];
      bl += at_true[k] - hat[k];
      for (int v = 0; v < 9; ++v) var[v] += raw[k] - shift[v][k] - edge[k];
      w += 1.0;
    }
    if (w < 1) continue;
    r.valid = true;
    r.used = static_cast<int>(w);
    r.sigma = sigma_hat, r.tau_hat = tau_hat, r.tau_meas = tau_meas, r.tau_true = tau_true;
    r.error = -err / w, r.model = -mod / w, r.threshold = -th / w, r.blur = -bl / w;
    r.fit = r.rerun - r.error;
    for (int v = 0; v < 9; ++v) r.variant[v] = -var[v] / w;
    r.sigma_all = sigma_all, r.sigma_clear = sigma_clear;
  }
  return out;
}

}  // namespace mct::bench
