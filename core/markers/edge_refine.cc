// Edge-line corner estimator. Profiles are sampled along the outward side normal n (s < 0 inside
// the border, s > 0 in the white margin) with bilinear interpolation; intensities are flipped for
// inverted prints so that the border is always dark. Lines n.x = c are fitted by total least
// squares in normalised (undistorted) coordinates if a camera is given, else in pixels.
#include "core/markers/edge_refine.h"

#include "core/markers/edge_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace mct {
namespace edge_internal {

// Sub-sample position (in steps from the profile start) where the profile rises through thr,
// the crossing nearest to the steepest rise among samples [lo, hi]; noise crossings on the
// plateaus are far from it.
bool LocateHalfLevel(const float* v, int lo, int hi, float thr, double* pos) {
  int steep = lo;
  for (int k = lo; k < hi; ++k)
    if (v[k + 1] - v[k] > v[steep + 1] - v[steep]) steep = k;
  for (int d = 0; d <= hi - lo; ++d) {
    for (int k : {steep - d, steep + d}) {
      if (k < lo || k >= hi) continue;
      if (v[k] < thr && v[k + 1] >= thr) {
        *pos = k + (thr - v[k]) / (v[k + 1] - v[k]);
        return true;
      }
    }
  }
  return false;
}

// Whether the sample at fraction u in [0,1] along side `side` has border-coloured inner
// neighbours within +-guard (fraction) along the side.
bool CleanSample(const MarkerBits& bits, int side, double u, double guard) {
  const int total = bits.n + 2;  // one border module on each side
  for (double uu : {u - guard, u, u + guard}) {
    const int j = std::clamp(static_cast<int>(uu * total), 0, total - 1);
    if (j == 0 || j == total - 1) continue;  // corner module: neighbour is the border
    const int b = j - 1, n = bits.n;
    bool ok = true;
    switch (side) {
      case 0:
        ok = bits.BorderColoured(0, b);
        break;  // top, left to right
      case 1:
        ok = bits.BorderColoured(b, n - 1);
        break;  // right, top to bottom
      case 2:
        ok = bits.BorderColoured(n - 1, n - 1 - b);
        break;  // bottom, right to left
      default:
        ok = bits.BorderColoured(n - 1 - b, 0);
        break;  // left, bottom to top
    }
    if (!ok) return false;
  }
  return true;
}

float Median(std::vector<float>& v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace edge_internal
using namespace edge_internal;

namespace {

struct Line {
  Eigen::Vector2d n;  // unit normal
  double c = 0.0;     // n . x = c
};

// v[j] = intensity at p + (s0 + j * step) n, j < m (flipped for polarity < 0); false if the
// profile leaves the image. A profile is a segment: with both ends inside the image every
// sample is, so the samples are taken without Bilinear's per-sample check.
bool SampleProfile(const cv::Mat& g, const Eigen::Vector2d& p, const Eigen::Vector2d& n, double s0,
                   double step, int m, int polarity, const float* lut, float* v) {
  const double s1 = s0 + (m - 1) * step;
  const auto inside = [&](double s) {
    const double x = p.x() + s * n.x(), y = p.y() + s * n.y();
    return x >= 0.0 && y >= 0.0 && x < g.cols - 1.001 && y < g.rows - 1.001;
  };
  if (!inside(s0) || !inside(s1)) return false;
  for (int j = 0; j < m; ++j) {
    const double s = s0 + j * step;
    v[j] = BilinearAt(g, p.x() + s * n.x(), p.y() + s * n.y(), lut);
  }
  if (polarity < 0)
    for (int j = 0; j < m; ++j) v[j] = 255.0f - v[j];
  return true;
}

// Per-sample levels of a dark-to-bright profile: darkest of the inner half, brightest of the outer.
inline void ProfileLevels(const float* v, int m, float* dark, float* bright) {
  const int mid = m / 2;
  *dark = v[0];
  *bright = v[m - 1];
  for (int k = 0; k <= mid; ++k) *dark = std::min(*dark, v[k]);
  for (int k = mid; k < m; ++k) *bright = std::max(*bright, v[k]);
}

bool LocateGradientPeak(const float* v, int m, double min_contrast, double* pos) {
  int best = -1;
  float g_best = 0.0f;
  for (int k = 1; k + 1 < m; ++k) {
    const float g = v[k + 1] - v[k - 1];
    if (g > g_best) g_best = g, best = k;
  }
  if (best < 2 || best > m - 3) return false;
  float lo = v[0], hi = v[m - 1];
  for (int k = 0; k < m; ++k) lo = std::min(lo, v[k]), hi = std::max(hi, v[k]);
  if (hi - lo < min_contrast) return false;
  const double gm = v[best] - v[best - 2], g0 = g_best, gp = v[best + 2] - v[best];
  double off = 0.0;
  if (gm > 0.0 && gp > 0.0) {  // log-parabola: exact for a Gaussian-blurred step
    const double a = std::log(gm), b = std::log(g0), c = std::log(gp);
    const double den = a - 2.0 * b + c;
    if (den < 0.0) off = 0.5 * (a - c) / den;
  } else {
    const double den = gm - 2.0 * g0 + gp;
    if (den < 0.0) off = 0.5 * (gm - gp) / den;
  }
  *pos = best + std::clamp(off, -1.0, 1.0);
  return true;
}

// Total least squares line through points[k] with use[k]; one round of outlier rejection.
bool FitLine(const std::vector<Eigen::Vector2d>& pts, std::vector<double>& use,
             std::vector<double>& res, double min_tol, double sigmas, Line* line) {
  for (int round = 0; round < 2; ++round) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    double w = 0.0;
    for (size_t k = 0; k < pts.size(); ++k) mean += use[k] * pts[k], w += use[k];
    if (w < 3.0) return false;
    mean /= w;
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (size_t k = 0; k < pts.size(); ++k) {
      const Eigen::Vector2d d = pts[k] - mean;
      cov += use[k] * d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    line->n = eig.eigenvectors().col(0);
    line->c = line->n.dot(mean);
    if (round == 1) break;
    res.clear();
    for (size_t k = 0; k < pts.size(); ++k)
      if (use[k] > 0.0) res.push_back(std::abs(line->n.dot(pts[k]) - line->c));
    std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
    const double tol = std::max(min_tol, sigmas * 1.4826 * res[res.size() / 2]);
    for (size_t k = 0; k < pts.size(); ++k)
      if (std::abs(line->n.dot(pts[k]) - line->c) > tol) use[k] = 0.0;
  }
  return true;
}

// +1 if the border is darker than its surroundings, -1 for inverted prints, 0 if unclear.
int Polarity(const cv::Mat& g, const std::array<Eigen::Vector2d, 4>& c, double r) {
  const Eigen::Vector2d centre = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  double sum = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d mid = 0.5 * (c[i] + c[(i + 1) % 4]);
    const Eigen::Vector2d out = (mid - centre).normalized();
    float a, b;
    if (!Bilinear(g, mid.x() + r * out.x(), mid.y() + r * out.y(), &a) ||
        !Bilinear(g, mid.x() - r * out.x(), mid.y() - r * out.y(), &b))
      continue;
    sum += a - b;
  }
  return sum > 0.0 ? 1 : (sum < 0.0 ? -1 : 0);
}

}  // namespace

bool EdgeLineOptions::Check(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(corner_margin_fraction >= 0.0 && corner_margin_fraction < 0.45))
    return fail("corner_margin_fraction must be in [0, 0.45)");
  if (!(min_corner_margin_px >= 0.0)) return fail("min_corner_margin_px must be >= 0");
  if (!(sample_spacing_px > 0.0)) return fail("sample_spacing_px must be > 0");
  if (max_samples_per_side < 3) return fail("max_samples_per_side must be >= 3");
  if (!(search_half_width_px >= 1.0)) return fail("search_half_width_px must be >= 1");
  if (!(profile_step_px > 0.0 && profile_step_px <= 0.5 * search_half_width_px))
    return fail("profile_step_px must be in (0, search_half_width_px / 2]");
  if (!(outlier_sigmas > 0.0 && min_outlier_px > 0.0)) return fail("outlier limits must be > 0");
  if (iterations < 1) return fail("iterations must be >= 1");
  if (!(symmetric_level_px >= 0.0 && symmetric_level_px < search_half_width_px))
    return fail("symmetric_level_px must be in [0, search_half_width_px)");
  if (!(max_bit_lift_px > 0.0)) return fail("max_bit_lift_px must be > 0");
  if (!(small_module_px >= 0.0)) return fail("small_module_px must be >= 0");
  if (model_levels_min_samples < 1) return fail("model_levels_min_samples must be >= 1");
  if (!(response_gamma >= 0.2 && response_gamma <= 5.0))
    return fail("response_gamma must be in [0.2, 5]");
  if (!response_lut.empty()) {
    if (response_lut.size() != 256) return fail("response_lut must have 256 entries");
    for (size_t i = 1; i < 256; ++i)
      if (!(response_lut[i] > response_lut[i - 1])) return fail("response_lut must increase");
  }
  return true;
}

namespace {

// Interior angle at corner i of the quad, radians.
double InteriorAngle(const std::array<Eigen::Vector2d, 4>& c, int i) {
  const Eigen::Vector2d u = (c[(i + 1) % 4] - c[i]).normalized();
  const Eigen::Vector2d w = (c[(i + 3) % 4] - c[i]).normalized();
  return std::acos(std::clamp(u.dot(w), -1.0, 1.0));
}

// Samples the profiles of one side (appended to scratch) around the current quad `c`.
// Near an acute corner the inner half of a profile would leave the marker through the adjacent
// side, so the corner margin grows as 1 / tan(angle).
bool SampleSide(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& c, int side,
                int polarity, const MarkerBits* bits, const EdgeLineOptions& o, int m, double s0,
                const float* lut, EdgeLineScratch* sc) {
  const Eigen::Vector2d a = c[side], b = c[(side + 1) % 4];
  const double len = (b - a).norm();
  const double reach = o.search_half_width_px + 1.5;  // profile depth + blur clearance
  double margins[2];
  for (int e = 0; e < 2; ++e) {
    const double angle = InteriorAngle(c, (side + e) % 4);
    margins[e] = std::max(o.corner_margin_fraction * len, o.min_corner_margin_px);
    if (angle < 0.5 * M_PI) margins[e] = std::max(margins[e], reach / std::tan(angle));
  }
  const double usable = len - margins[0] - margins[1];
  if (usable < std::max(2.0, 0.25 * len)) return false;
  const Eigen::Vector2d d = (b - a) / len;
  const Eigen::Vector2d centre = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  Eigen::Vector2d n(d.y(), -d.x());
  if (n.dot(0.5 * (a + b) - centre) < 0.0) n = -n;
  const int k_max =
      std::min(o.max_samples_per_side, 1 + static_cast<int>(usable / o.sample_spacing_px));
  const double spacing = usable / std::max(1, k_max - 1);
  const bool with_bits = bits && bits->n > 0 && o.use_marker_bits;
  const double guard = with_bits ? 0.35 / (bits->n + 2) : 0.0;
  for (int k = 0; k < k_max; ++k) {
    const double t = margins[0] + k * spacing;
    const Eigen::Vector2d p = a + t * d;
    const size_t base = sc->profiles.size();
    sc->profiles.resize(base + m);
    float* v = sc->profiles.data() + base;
    if (!SampleProfile(gray, p, n, s0, o.profile_step_px, m, polarity, lut, v)) {
      sc->profiles.resize(base);
      continue;
    }
    EdgeSample es;
    es.side = side;
    es.base = p;
    es.normal = n;
    es.clean = with_bits && CleanSample(*bits, side, t / len, guard);
    ProfileLevels(v, m, &es.dark, &es.bright);
    sc->samples.push_back(es);
  }
  return true;
}

// Dark and bright levels of one side: the bright margin from all its samples, the dark border
// from samples whose inner neighbour is border-coloured (elsewhere a white bit within the blur
// radius lifts the profile minimum, and a too-bright dark level moves the crossing outward),
// falling back to the marker's clean samples, then to all samples of the side.
template <class Dark, class Bright>
void SideLevelsOf(const EdgeLineScratch& sc, int side, std::vector<float>& tmp, Dark dark_of,
                  Bright bright_of, float* dark, float* bright) {
  tmp.clear();
  for (size_t k = 0; k < sc.samples.size(); ++k)
    if (sc.samples[k].side == side) tmp.push_back(bright_of(k));
  *bright = tmp.empty() ? 255.0f : Median(tmp);
  for (int pass = 0; pass < 3; ++pass) {
    tmp.clear();
    for (size_t k = 0; k < sc.samples.size(); ++k) {
      const EdgeSample& e = sc.samples[k];
      if ((pass == 2 || e.clean) && (pass == 1 || e.side == side)) tmp.push_back(dark_of(k));
    }
    if (tmp.size() >= 3 || (pass == 2 && !tmp.empty())) {
      *dark = Median(tmp);
      return;
    }
  }
  *dark = 0.0f;
}
void SideLevels(const EdgeLineScratch& sc, int side, std::vector<float>& tmp, float* dark,
                float* bright) {
  SideLevelsOf(
      sc, side, tmp, [&](size_t k) { return sc.samples[k].dark; },
      [&](size_t k) { return sc.samples[k].bright; }, dark, bright);
}

bool IntersectLines(const std::array<Line, 4>& lines, const Camera* camera,
                    std::array<Eigen::Vector2d, 4>* c) {
  for (int i = 0; i < 4; ++i) {  // corner i = side (i-1) x side i
    const Line& l1 = lines[(i + 3) % 4];
    const Line& l2 = lines[i];
    const double det = l1.n.x() * l2.n.y() - l1.n.y() * l2.n.x();
    if (std::abs(det) < 0.17) return false;  // sides closer than ~10 deg to parallel
    Eigen::Vector2d x((l1.c * l2.n.y() - l2.c * l1.n.y()) / det,
                      (l1.n.x() * l2.c - l2.n.x() * l1.c) / det);
    if (camera && !Project(*camera, Eigen::Vector3d(x.x(), x.y(), 1.0), &x)) return false;
    if (!x.allFinite()) return false;
    (*c)[i] = x;
  }
  return true;
}

// Linear interpolation of a profile at fractional index x (caller keeps x in [0, m - 1]).
inline double ProfileAt(const float* v, double x) {
  const int i = static_cast<int>(x);
  const double f = x - i;
  return f <= 0.0 ? v[i] : v[i] + f * (v[i + 1] - v[i]);
}

// Threshold of one side from the point symmetry of a blurred step: for any symmetric blur,
// v(s0 - W) + v(s0 + W) = dark + bright exactly at the edge s0, however far the plateaus are.
// The min / max levels of short profiles are not: on 10-20 px markers the white margin's max
// stays below the printed white (measured: 219 vs 225 at 0.8 px blur), which put the 50 % level
// low and every edge ~0.01 px inwards. Uses clean samples only (a white bit inside lifts the
// inner half) at their crossing of the first threshold; the median over the samples of the sides in
// side_mask.
float SymmetricThreshold(EdgeLineScratch& sc, unsigned side_mask, const std::vector<double>* use,
                         int m, int half, int window, const EdgeLineOptions& o, float thr,
                         bool* measured) {
  *measured = false;
  const double w = o.symmetric_level_px / o.profile_step_px;  // in profile steps
  sc.levels.clear();
  for (size_t k = 0; k < sc.samples.size(); ++k) {
    const EdgeSample& e = sc.samples[k];
    if (!(side_mask >> e.side & 1u) || !e.clean || (use && !((*use)[k] > 0.0))) continue;
    const float* v = sc.profiles.data() + k * m;
    double pos = 0.0;
    if (!LocateHalfLevel(v, half - window, half + window, thr, &pos)) continue;
    if (pos - w < 0.0 || pos + w > m - 1.0) continue;
    sc.levels.push_back(static_cast<float>(0.5 * (ProfileAt(v, pos - w) + ProfileAt(v, pos + w))));
  }
  if (sc.levels.size() < 3) return thr;
  *measured = true;
  return Median(sc.levels);
}

// Total least squares line of every side over its points (outliers get weight 0).
bool FitSides(const EdgeLineOptions& o, double unit, EdgeLineScratch* sc,
              std::array<Line, 4>* lines) {
  for (int side = 0; side < 4; ++side) {
    sc->side_points.clear();
    sc->side_weights.clear();
    for (size_t k = 0; k < sc->points.size(); ++k)
      if (sc->point_side[k] == side) {
        sc->side_points.push_back(sc->points[k]);
        sc->side_weights.push_back(sc->weights[k]);
      }
    if (!FitLine(sc->side_points, sc->side_weights, sc->residuals, o.min_outlier_px * unit,
                 o.outlier_sigmas, &(*lines)[side]))
      return false;
    for (size_t k = 0, j = 0; k < sc->points.size(); ++k)
      if (sc->point_side[k] == side) sc->weights[k] = sc->side_weights[j++];
  }
  return true;
}

}  // namespace

void EdgeLineScratch::Reserve(const EdgeLineOptions& o) {
  const size_t n = 4 * static_cast<size_t>(std::max(0, o.max_samples_per_side));
  const size_t m =
      2 * static_cast<size_t>(std::lround(o.search_half_width_px / o.profile_step_px)) + 1;
  samples.reserve(n);
  profiles.reserve(n * m);
  levels.reserve(n);
  points.reserve(n);
  side_points.reserve(n);
  for (auto* v : {&weights, &residuals, &offsets, &threshold_use, &side_weights, &mid_shift,
                  &mid_use, &mid_rms, &mid_hdd})
    v->reserve(n);
  mid_terms.reserve(4 * n);
  point_side.reserve(n);
  model_cells.reserve(n * kMaxEdgeModelCells);
  model_cell_counts.reserve(n);
  model_dark.reserve(n);
  model_adjacent.reserve(4 * n);
  model_bright.reserve(n);
  response_table.reserve(256);
}

bool RefineCornersEdgeLines(const cv::Mat& gray, const Camera* camera, const MarkerBits* bits,
                            const EdgeLineOptions& o, EdgeLineScratch* sc,
                            std::array<Eigen::Vector2d, 4>* corners) {
  CV_Assert(gray.type() == CV_8UC1);
  const int polarity = Polarity(gray, *corners, o.search_half_width_px);
  if (polarity == 0) return false;
  const int m = 2 * static_cast<int>(std::lround(o.search_half_width_px / o.profile_step_px)) + 1;
  const double s0 = -0.5 * (m - 1) * o.profile_step_px;
  const double unit = camera ? 2.0 / (camera->fx() + camera->fy()) : 1.0;  // px -> normalised
  const float* lut = ResponseTable(o, sc);
  std::array<Eigen::Vector2d, 4> c = *corners;
  for (int iter = 0; iter < o.iterations; ++iter) {
    // From the current quad, not the initial one: aruco's raw quads are 0.5-1 px small, and a
    // choice fixed by them made the result depend on where the refinement started (a predicted
    // quad at the true size gave 0.1-0.25 px larger corners on markers near the limit).
    double perimeter = 0.0;
    for (int i = 0; i < 4; ++i) perimeter += (c[(i + 1) % 4] - c[i]).norm();
    const bool small_modules = bits && bits->n > 0 && o.use_marker_bits &&
                               perimeter / (4.0 * (bits->n + 2)) < o.small_module_px;
    sc->profiles.clear();
    sc->samples.clear();
    for (int side = 0; side < 4; ++side)
      if (!SampleSide(gray, c, side, polarity, bits, o, m, s0, lut, sc)) return false;
    sc->last_quad = c;
    // After the first pass the lines are within a few 0.1 px: search the crossing near s = 0 only.
    const int half = (m - 1) / 2;
    const int window =
        iter == 0 ? half : std::min(half, static_cast<int>(std::ceil(1.25 / o.profile_step_px)));
    std::array<Line, 4> lines;
    sc->points.clear();
    sc->weights.clear();
    sc->point_side.clear();
    // Blur-model offsets of every sample (last pass only: earlier passes only place profiles).
    const unsigned wide = small_modules ? WideSides(c) : 0xFu;
    const bool half_level = o.locator == EdgeLocator::kHalfLevel;
    double sigma =
        small_modules && half_level ? EstimateSigma(*sc, wide, m, o.profile_step_px) : 0.0;
    // Steep views of 15-19 px markers have < 8 clean samples on the wide sides: the blur from
    // all four sides' clean samples then, so that the model below still applies.
    if (small_modules && half_level && sigma == 0.0 && o.model_levels)
      sigma = EstimateSigma(*sc, 0xFu, m, o.profile_step_px, o.model_levels_min_samples);
    // Experimental, off (EdgeLineOptions::fit_model_levels): no blur estimate from the wide
    // sides; the print's levels and the blur fitted to all profiles through the model instead.
    ModelLevelFit fit;
    const bool fitted = small_modules && half_level && sigma == 0.0 && o.fit_model_levels &&
                        iter + 1 == o.iterations &&
                        FitModelLevels(*bits, c, m, s0, o.profile_step_px, o.min_contrast,
                                       o.max_bit_lift_px, sc, &fit);
    if (fitted) sigma = fit.sigma;
    // Experimental, off (EdgeLineOptions::fit_mid_level): the mid level fitted below needs the
    // model's cells; without a blur estimate from the wide sides, all sides' (or 1 px) to start.
    const bool mid = small_modules && half_level && iter + 1 == o.iterations && !fitted &&
                     o.fit_mid_level && o.symmetric_level_px > 0.0;
    const bool mid_sigma = mid && (o.fit_mid_level_sigma || sigma == 0.0);
    if (mid && sigma == 0.0) sigma = EstimateSigma(*sc, 0xFu, m, o.profile_step_px, 3);
    if (mid && !(sigma > 0.3 && sigma < 2.5)) sigma = 1.0;
    sc->last_mid = false;
    sc->last_fitted = fitted;
    sc->last_black = fitted ? fit.black : 0.0;
    sc->last_white = fitted ? fit.white : 0.0;
    // The fit's offsets are its own model's (FitModelLevels); the stages below that re-solve the
    // offsets of ModelOffsets' cells are for the markers it did not fit.
    const bool model = fitted ? o.correct_bit_lift
                              : small_modules && o.correct_bit_lift && iter + 1 == o.iterations &&
                                    half_level && ModelOffsets(*bits, c, wide, o, sigma, sc);
    // Small modules: one threshold per marker, from the sides whose quiet zone and border are
    // widest across (see WideSides).
    const bool symmetric = small_modules && half_level && o.symmetric_level_px > 0.0;
    float marker_thr = 0.0f;
    sc->last_levels_clear = !small_modules;
    if (symmetric) {
      float dark = 0.0f, bright = 0.0f;
      SideLevels(*sc, WidestSide(c), sc->levels, &dark, &bright);
      const bool clear = sigma > 0.2 && sigma < 3.0 &&
                         MarkClearSamples(*bits, c, wide, sigma, o.symmetric_level_px, sc) >= 3;
      bool measured = false;
      marker_thr = SymmetricThreshold(*sc, wide, clear ? &sc->threshold_use : nullptr, m, half,
                                      window, o, 0.5f * (dark + bright), &measured);
      sc->last_levels_clear = clear && measured;  // (the bit-lift model: checked below)
      // Experimental, off (EdgeLineOptions::dark_from_interior): without clear samples both the
      // symmetric level and the minima read a border lifted by white bits; the print's black
      // from the marker's solid black modules instead, the model's offsets at the mid level.
      float interior = 0.0f;
      if (o.dark_from_interior && !clear && !fitted &&
          InteriorDark(gray, *bits, c, polarity, &sc->levels, &interior)) {
        marker_thr = 0.5f * (interior + bright);
        if (model) ModelOffsetsAt(0.5, o, sigma, sc);
      }
      // Experimental (off by default, see EdgeLineOptions). The model's level over the samples
      // the measured one used: with the adjacent quiet zones modelled, clean samples near a
      // corner are lifted in the model too, and the clear ones (MarkClearSamples) are not.
      if (model && !fitted && measured && clear && o.model_adjacent_margins)
        ModelOffsetsAt(ModelSymmetricLevel(wide, &sc->threshold_use, o.symmetric_level_px, sigma,
                                           o.model_sampling, sc),
                       o, sigma, sc);
      // Without a symmetric threshold it is the plain mid level of the measured minima and
      // maxima, which the model predicts per sample: the offsets of that level's model value.
      if (model && !fitted && !measured && o.model_levels) {
        ModelProfileLevels(sigma, m, s0, o.profile_step_px, sc);
        float mdark = 0.0f, mbright = 1.0f;
        SideLevelsOf(
            *sc, WidestSide(c), sc->levels, [&](size_t k) { return sc->model_dark[k]; },
            [&](size_t k) { return sc->model_bright[k]; }, &mdark, &mbright);
        ModelOffsetsAt(0.5 * (mdark + mbright), o, sigma, sc);
      }
      if (fitted) marker_thr = static_cast<float>(0.5 * (fit.black + fit.white));
      MidLevelFit mf;
      if (mid && model &&
          FitMidLevel(sigma, mid_sigma, m, s0, o.profile_step_px, o.symmetric_level_px,
                      o.min_contrast, sc, &mf)) {
        // The cells' along-side weights follow the blur: re-solved at the fitted one.
        if (mf.sigma != sigma) ModelOffsets(*bits, c, wide, o, sigma = mf.sigma, sc);
        ModelOffsetsAt(0.5, o, sigma, sc);
        marker_thr = static_cast<float>(0.5 * (mf.black + mf.white));
        sc->last_mid = true;
        sc->last_black = mf.black;
        sc->last_white = mf.white;
      }
    }
    if (small_modules && o.correct_bit_lift && !model) sc->last_levels_clear = false;
    sc->last_polarity = polarity;
    sc->last_sigma = sigma;
    sc->last_tau = model ? sc->model_tau : 0.5;
    // The tone curve's bias from the border's width (last pass: earlier ones place profiles).
    const bool tone =
        bits && bits->n > 0 && o.correct_tone_bias && half_level && iter + 1 == o.iterations;
    if (tone) {
      const double sig = sigma > 0.0 ? sigma : EstimateSigma(*sc, 0xFu, m, o.profile_step_px);
      SampleBorderWidths(gray, *bits, c, polarity, sig > 0.0 ? sig : 1.0,
                         model ? sc->model_tau : 0.5, o, sc, lut);
    }
    for (int side = 0; side < 4; ++side) {
      float dark = 0.0f, bright = 0.0f;
      SideLevels(*sc, side, sc->levels, &dark, &bright);
      if (bright - dark < o.min_contrast) return false;
      float thr = 0.5f * (dark + bright);
      if (symmetric) thr = marker_thr;
      double tone_bias = 0.0;
      if (tone && BorderWidthBias(*bits, thr, o.profile_step_px, sc, &tone_bias))
        tone_bias = std::clamp(tone_bias, -1.0, 1.0);
      if (side == 0) sc->tone_bias_px = tone_bias;
      sc->last_threshold[side] = thr;
      const size_t first = sc->points.size();
      for (size_t k = 0; k < sc->samples.size(); ++k) {
        const EdgeSample& e = sc->samples[k];
        if (e.side != side) continue;
        const float* v = sc->profiles.data() + k * m;
        double pos = 0.0;
        const bool found = o.locator == EdgeLocator::kHalfLevel
                               ? LocateHalfLevel(v, half - window, half + window, thr, &pos)
                               : LocateGradientPeak(v, m, o.min_contrast, &pos);
        if (!found) continue;
        const double shift = (model ? sc->offsets[k] : 0.0) - tone_bias;
        Eigen::Vector2d q = e.base + (s0 + pos * o.profile_step_px - shift) * e.normal;
        if (camera && !Unproject(*camera, q, &q)) continue;
        sc->points.push_back(q);
        sc->weights.push_back(1.0);
        sc->point_side.push_back(side);
      }
      if (sc->points.size() - first < 4) return false;
    }
    if (!FitSides(o, unit, sc, &lines)) return false;
    if (!IntersectLines(lines, camera, &c)) return false;
  }
  // Sanity: the refinement is a sub-pixel correction of OpenCV's corners, not a jump.
  for (int i = 0; i < 4; ++i) {
    const double side = ((*corners)[(i + 1) % 4] - (*corners)[i]).norm();
    if ((c[i] - (*corners)[i]).norm() > std::max(3.0, 0.2 * side)) return false;
  }
  *corners = c;
  return true;
}

}  // namespace mct
