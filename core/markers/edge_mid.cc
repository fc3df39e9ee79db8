// The print's mid level of a small-module marker fitted to its edge band through the blur model
// (EdgeLineOptions::fit_mid_level, experimental): the fast form of edge_fit.cc's fit for every
// small marker, not only those without a blur estimate. docs/benchmarks.md "What shrinks the
// steep markers" (session 16) found the symmetric threshold's level and the model's own level
// tau_hat disagree by 0.2-0.6 % of the contrast on 14-25 px steep views (every crossing outwards)
// and the fitted mid level the best lead, but edge_fit.cc's 13-parameter Levenberg-Marquardt
// over every profile point took several ms per marker. Here the model's cells are fixed (those
// ModelOffsets found), only the points within +-band of the edge are read (no quiet zone's end to
// model: it is 1.5-3 px out), and the unknowns are the black, the contrast (linear), optionally
// the blur, and one shift per sample, eliminated per sample (a 3 x 3 system per Gauss-Newton
// step): O(points of the edge band) per step, a few steps.
#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "core/markers/edge_model.h"

namespace mct::edge_internal {
namespace {

constexpr double kMidMinSigma = 0.3, kMidMaxSigma = 2.5;  // px: the fit's range of the blur
constexpr double kMidSigmaStep = 1e-3;                    // px: derivative in sigma, cells fixed
constexpr double kMidMaxShift = 0.75;  // px: a sample's shift from the current side
constexpr int kMidSteps = 3;           // Gauss-Newton steps per round

struct MidGlobals {
  double black = 0.0, contrast = 0.0, sigma = 1.0;
};

// One Gauss-Newton step over the samples in use (sc->mid_use), the shifts in sc->mid_shift
// (next null: only the residuals); returns the sum of squared residuals before the step (per
// sample RMS in sc->mid_rms), < 0 if the step failed.
double MidStep(const MidGlobals& g, bool fit_sigma, int m, double s0, double step, double band,
               EdgeLineScratch* sc, MidGlobals* next) {
  const size_t ns = sc->samples.size();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double sum = 0.0;
  for (size_t k = 0; k < ns; ++k) {
    const float* v = sc->profiles.data() + k * m;
    const EdgeModelCell* cells = &sc->model_cells[k * kMaxEdgeModelCells];
    const int n = sc->model_cell_counts[k];
    const double* adj = &sc->model_adjacent[4 * k];
    Eigen::Vector3d hgd = Eigen::Vector3d::Zero(), rg = Eigen::Vector3d::Zero();
    Eigen::Matrix3d hgg = Eigen::Matrix3d::Zero();
    double hdd = 0.0, rd = 0.0, sk = 0.0;
    int points = 0;
    for (int j = 0; j < m; ++j) {
      const double s = s0 + j * step;
      if (std::abs(s) > band) continue;
      const double x = s - sc->mid_shift[k];
      double slope = 0.0, unused = 0.0;
      const double f = ModelProfile(cells, n, g.sigma, x, &slope, adj);
      const double r = v[j] - (g.black + g.contrast * f);
      sk += r * r, ++points;
      if (!(sc->mid_use[k] > 0.0) || !next) continue;
      const double fs =
          fit_sigma ? (ModelProfile(cells, n, g.sigma + kMidSigmaStep, x, &unused, adj) - f) /
                          kMidSigmaStep
                    : 0.0;
      const Eigen::Vector3d jg(1.0, f, g.contrast * fs);
      const double jd = -g.contrast * slope;
      hgg += jg * jg.transpose();
      hgd += jg * jd;
      hdd += jd * jd;
      rg += jg * r;
      rd += jd * r;
    }
    sc->mid_rms[k] = std::sqrt(sk / std::max(1, points));
    if (!(sc->mid_use[k] > 0.0)) continue;
    sum += sk;
    if (!next) continue;
    hdd += 1e-6 * g.contrast * g.contrast + 1e-9;  // a flat profile: no shift
    S += hgg - hgd * hgd.transpose() / hdd;
    t += rg - hgd * rd / hdd;
    for (int i = 0; i < 3; ++i) sc->mid_terms[4 * k + i] = hgd(i);
    sc->mid_terms[4 * k + 3] = rd / hdd;
    sc->mid_hdd[k] = hdd;
  }
  if (!next) return sum;
  if (!fit_sigma) S.row(2).setZero(), S.col(2).setZero(), S(2, 2) = 1.0, t(2) = 0.0;
  const Eigen::Vector3d dg = S.ldlt().solve(t);
  if (!dg.allFinite()) return -1.0;
  next->black = g.black + dg(0);
  next->contrast = g.contrast + dg(1);
  next->sigma = std::clamp(g.sigma + dg(2), kMidMinSigma, kMidMaxSigma);
  for (size_t k = 0; k < ns; ++k) {
    if (!(sc->mid_use[k] > 0.0)) continue;
    const double* h = &sc->mid_terms[4 * k];
    const double dd = h[3] - (h[0] * dg(0) + h[1] * dg(1) + h[2] * dg(2)) / sc->mid_hdd[k];
    sc->mid_shift[k] = std::clamp(sc->mid_shift[k] + dd, -kMidMaxShift, kMidMaxShift);
  }
  return sum;
}

void MidSolve(bool fit_sigma, int m, double s0, double step, double band, EdgeLineScratch* sc,
              MidGlobals* g) {
  for (int it = 0; it < kMidSteps; ++it) {
    MidGlobals next;
    if (MidStep(*g, fit_sigma, m, s0, step, band, sc, &next) < 0.0) return;
    const bool done = std::abs(next.black - g->black) < 0.01 &&
                      std::abs(next.contrast - g->contrast) < 0.01 &&
                      std::abs(next.sigma - g->sigma) < 1e-3;
    *g = next;
    if (done) return;
  }
}

}  // namespace

bool FitMidLevel(double sigma, bool fit_sigma, int m, double s0, double step, double band_px,
                 double min_contrast, EdgeLineScratch* sc, MidLevelFit* fit) {
  const size_t ns = sc->samples.size();
  if (ns < 8 || sc->model_cell_counts.size() != ns) return false;
  MidGlobals g;
  std::vector<float>& tmp = sc->levels;
  tmp.clear();
  for (const EdgeSample& e : sc->samples) tmp.push_back(e.dark);
  g.black = Median(tmp);
  tmp.clear();
  for (const EdgeSample& e : sc->samples) tmp.push_back(e.bright);
  g.contrast = Median(tmp) - g.black;
  g.sigma = sigma;
  if (!(g.contrast >= min_contrast)) return false;
  sc->mid_shift.assign(ns, 0.0);
  sc->mid_use.assign(ns, 1.0);
  sc->mid_rms.assign(ns, 0.0);
  sc->mid_terms.assign(4 * ns, 0.0);
  sc->mid_hdd.assign(ns, 1.0);
  MidSolve(fit_sigma, m, s0, step, band_px, sc, &g);
  // One round of rejection: samples whose band does not fit (a neighbour, a reflection).
  MidStep(g, false, m, s0, step, band_px, sc, nullptr);
  tmp.assign(sc->mid_rms.begin(), sc->mid_rms.end());
  const double typical = Median(tmp);
  int kept = 0;
  for (size_t k = 0; k < ns; ++k) {
    sc->mid_use[k] = sc->mid_rms[k] <= 3.0 * typical + 1.0 ? 1.0 : 0.0;
    kept += sc->mid_use[k] > 0.0;
  }
  if (kept < 8) return false;
  if (kept < static_cast<int>(ns)) MidSolve(fit_sigma, m, s0, step, band_px, sc, &g);
  if (!(g.contrast >= min_contrast) || !(g.sigma > kMidMinSigma && g.sigma < kMidMaxSigma))
    return false;
  fit->black = g.black;
  fit->white = g.black + g.contrast;
  fit->sigma = g.sigma;
  fit->samples = kept;
  fit->rms = typical;
  return true;
}

}  // namespace mct::edge_internal
