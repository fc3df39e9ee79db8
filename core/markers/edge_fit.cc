// The print's black, white and blur of a small-module marker fitted to all its edge profiles
// through the blur model (edge_model.cc), for the markers that give EstimateSigma too few clean
// samples (docs/benchmarks.md "The rescued markers' bias"). On their 1.3-2.3 px modules the
// border between the white margin and the white bits never reaches the print's black, so the
// measured minima are not the dark level (40-76 grey for a black of 25) and the mid level
// between them and the white puts every side outwards. The model predicts how far above the
// black each profile stays for a given blur; fitting black, contrast, blur, a shift and a turn
// per side and the quiet zone's end to every profile value of every sample inverts that.
// Measured (docs/benchmarks.md "The black level fitted through the blur model"): the threshold
// within 2 grey of the print's mid level at 0.5-1.1 px blur, but the sizes not at 1.1 px.
#include "core/markers/edge_model.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace mct::edge_internal {
namespace {

constexpr int kParams = 13;  // black, contrast, sigma, per side a shift and a turn, quiet zone
constexpr double kMinSigma = 0.3;  // px: the fit's range of the blur
constexpr double kMaxSigma = 2.5;
constexpr double kSigmaStep = 1e-3;  // px: numerical derivative in sigma

// White bit modules within the blur of every sample for blur sigma (cells[k * kCells], counts[k]):
// bit rows 1-3 and the sample's column +-2, wider than NearbyWhiteCells (rows 1-2, +-1) since the
// fit reads every profile point, 2.5 px deep, not only the crossing.
constexpr int kCells = 15;
void CellsFor(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad, double sigma,
              const EdgeLineScratch& sc, std::vector<EdgeModelCell>* cells,
              std::vector<int>* counts) {
  const Eigen::Matrix3d H = SquareToQuad(quad);
  cells->resize(sc.samples.size() * kCells);
  counts->resize(sc.samples.size());
  for (size_t k = 0; k < sc.samples.size(); ++k) {
    const EdgeSample& e = sc.samples[k];
    const Eigen::Vector2d& a = quad[e.side];
    const Eigen::Vector2d ab = quad[(e.side + 1) % 4] - a;
    const double u = (e.base - a).dot(ab) / ab.squaredNorm();
    (*counts)[k] = NearbyWhiteCells(bits, H, e, u, sigma, &(*cells)[k * kCells], 3, 2, kCells);
  }
}

// Model value of one profile point and its partial derivatives: in s (the model depth), in the
// quiet zone's end q_end (px from the edge along the normal) and in the level g beyond it. The
// white margin ends at q_end with level g beyond (0 = black, 1 = white): on 12-16 px markers
// with a quiet zone of a quarter side it ends 1.5-3 px out, within the profiles (measured: the
// profiles' outer end 10-25 grey below a margin without end). The same profile as the crossing
// offsets' (ModelCrossing), so that the levels and the offsets come from one model; evaluated
// as the bilinear sampler sees it (the four pixel centres around each point) the fit was measured
// better at 0.9 m and worse at 1.3 m (docs/benchmarks.md), so it is not.
struct ModelPoint {
  double f = 0.0, ds = 0.0, dq = 0.0, dg = 0.0;
};
ModelPoint PointModel(const EdgeModelCell* cells, int n, double sigma, double s, double q_end,
                      double g) {
  ModelPoint out;
  const double f = ModelProfile(cells, n, sigma, s, &out.ds);
  const double z = (s - q_end) / sigma;
  const double pdf = std::exp(-0.5 * z * z) / (sigma * std::sqrt(2.0 * M_PI));
  const double cdf = 0.5 * std::erfc(-z * M_SQRT1_2);
  out.f = f - (1.0 - g) * cdf;
  out.ds -= (1.0 - g) * pdf;
  out.dq = (1.0 - g) * pdf;
  out.dg = cdf;
  return out;
}

struct Params {
  double black = 0.0, contrast = 0.0, sigma = 1.0;
  std::array<double, 4> shift{}, turn{};
  double quiet = 2.0, beyond = 0.5;  // quiet zone (modules) and the level beyond it (0..1)
  // Shift of sample e (px along its normal) at t px along its side from the side's middle.
  double At(const EdgeSample& e, double t) const { return shift[e.side] + turn[e.side] * t; }
};
}  // namespace

bool FitModelLevels(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad, int m,
                    double s0, double step, double min_contrast, double max_offset_px,
                    EdgeLineScratch* sc, ModelLevelFit* fit) {
  const size_t ns = sc->samples.size();
  if (ns < 8) return false;
  // Start: the measured levels' medians and the 25-75 % rise of all samples.
  std::vector<float>& tmp = sc->levels;
  Params p;
  tmp.clear();
  for (const EdgeSample& e : sc->samples) tmp.push_back(e.dark);
  p.black = Median(tmp);
  tmp.clear();
  for (const EdgeSample& e : sc->samples) tmp.push_back(e.bright);
  p.contrast = Median(tmp) - p.black;
  if (!(p.contrast >= min_contrast)) return false;
  p.sigma = EstimateSigma(*sc, 0xFu, m, step, 1);
  if (!(p.sigma > kMinSigma && p.sigma < kMaxSigma)) p.sigma = 1.0;
  std::vector<EdgeModelCell> cells, cells_h;
  std::vector<int> counts, counts_h;
  std::vector<double> use(ns, 1.0), rms(ns, 0.0), along(ns), module(ns);
  const Eigen::Matrix3d H = SquareToQuad(quad);
  for (size_t k = 0; k < ns; ++k) {
    const EdgeSample& e = sc->samples[k];
    const Eigen::Vector2d a = quad[e.side], b = quad[(e.side + 1) % 4];
    along[k] = (e.base - 0.5 * (a + b)).dot((b - a).normalized());
    const double u = (e.base - a).dot(b - a) / (b - a).squaredNorm();
    module[k] = (SidePoint(H, e.side, u, -1.0 / (bits.n + 2)) - e.base).dot(e.normal);
  }
  using Vec = Eigen::Matrix<double, kParams, 1>;
  using Mat = Eigen::Matrix<double, kParams, kParams>;
  // Sum of squared residuals at q over the samples in use (per sample RMS in rms); with JtJ, the
  // normal equations too.
  const auto evaluate = [&](const Params& q, Mat* JtJ, Vec* Jtr) {
    CellsFor(bits, quad, q.sigma, *sc, &cells, &counts);
    if (JtJ) {
      CellsFor(bits, quad, q.sigma + kSigmaStep, *sc, &cells_h, &counts_h);
      JtJ->setZero();
      Jtr->setZero();
    }
    double sum = 0.0;
    for (size_t k = 0; k < ns; ++k) {
      const EdgeSample& e = sc->samples[k];
      const float* v = sc->profiles.data() + k * m;
      const EdgeModelCell* c0 = &cells[k * kCells];
      double sk = 0.0;
      int n = 0;
      for (int j = 0; j < m; ++j) {
        const double s = s0 + j * step - q.At(e, along[k]);
        const double qe = q.quiet * module[k];
        const ModelPoint mp = PointModel(c0, counts[k], q.sigma, s, qe, q.beyond);
        const double r = v[j] - (q.black + q.contrast * mp.f);
        sk += r * r, ++n;
        if (!(use[k] > 0.0) || !JtJ) continue;
        const ModelPoint mh =
            PointModel(&cells_h[k * kCells], counts_h[k], q.sigma + kSigmaStep, s, qe, q.beyond);
        Vec J = Vec::Zero();
        J(0) = 1.0;
        J(1) = mp.f;
        J(2) = q.contrast * (mh.f - mp.f) / kSigmaStep;
        J(3 + e.side) = -q.contrast * mp.ds;
        J(7 + e.side) = -q.contrast * mp.ds * along[k];
        J(11) = q.contrast * mp.dq * module[k];
        J(12) = q.contrast * mp.dg;
        *JtJ += J * J.transpose();
        *Jtr += J * r;
      }
      rms[k] = std::sqrt(sk / std::max(1, n));
      if (use[k] > 0.0) sum += sk;
    }
    return sum;
  };
  const auto solve = [&]() {
    double lambda = 1e-3;
    Mat JtJ;
    Vec Jtr;
    double cost = evaluate(p, &JtJ, &Jtr);
    for (int it = 0; it < 15; ++it) {
      Mat A = JtJ;
      A.diagonal() *= 1.0 + lambda;
      const Vec dp = A.ldlt().solve(Jtr);
      if (!dp.allFinite()) return;
      Params q = p;
      q.black += dp(0);
      q.contrast += dp(1);
      q.sigma = std::clamp(q.sigma + dp(2), kMinSigma, kMaxSigma);
      for (int i = 0; i < 4; ++i) {
        q.shift[i] = std::clamp(q.shift[i] + dp(3 + i), -1.0, 1.0);
        q.turn[i] = std::clamp(q.turn[i] + dp(7 + i), -0.2, 0.2);
      }
      q.quiet = std::clamp(q.quiet + dp(11), 0.3, 8.0);
      q.beyond = std::clamp(q.beyond + dp(12), -0.2, 1.2);
      const double next = evaluate(q, nullptr, nullptr);
      if (next < cost) {
        p = q;
        lambda = std::max(1e-6, 0.3 * lambda);
        const bool done = cost - next < 1e-6 * cost;
        cost = evaluate(p, &JtJ, &Jtr);
        if (done) return;
      } else {
        lambda *= 10.0;
        if (lambda > 1e4) return;
      }
    }
  };
  solve();
  evaluate(p, nullptr, nullptr);  // the samples' RMS at the solution
  // One round of rejection: samples whose profile does not fit (a neighbour, a reflection).
  tmp.assign(rms.begin(), rms.end());
  const double typical = Median(tmp);
  int kept = 0;
  for (size_t k = 0; k < ns; ++k) {
    use[k] = rms[k] <= 3.0 * typical + 1.0 ? 1.0 : 0.0;
    kept += use[k] > 0.0;
  }
  if (kept < 8) return false;
  if (kept < static_cast<int>(ns)) solve();
  evaluate(p, nullptr, nullptr);
  if (!(p.contrast >= min_contrast) || !(p.sigma > kMinSigma && p.sigma < kMaxSigma)) return false;
  // The crossing offsets of the mid level (as ModelOffsetsAt's) with the same cells, so that the
  // levels and the offsets come from one model.
  CellsFor(bits, quad, p.sigma, *sc, &cells, &counts);
  sc->offsets.resize(ns);
  for (size_t k = 0; k < ns; ++k)
    sc->offsets[k] = std::clamp(ModelCrossing(&cells[k * kCells], counts[k], p.sigma, 0.5),
                                -max_offset_px, max_offset_px);
  sc->model_tau = 0.5;
  fit->black = p.black;
  fit->white = p.black + p.contrast;
  fit->sigma = p.sigma;
  fit->samples = kept;
  fit->rms = typical;
  fit->quiet = p.quiet;
  fit->beyond = p.beyond;
  fit->shift = p.shift;
  fit->turn = p.turn;
  return true;
}

}  // namespace mct::edge_internal
