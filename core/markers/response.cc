// Per-camera response estimate (see response.h). Each evaluation of a candidate gamma refines
// every kept marker with its pixels linearised by it (the estimator's own threshold and blur
// model then apply as in linear light) and measures its border's width there; the pooled median
// of the width deficits b falls monotonically with gamma (under-linearised: crossings in the
// dark, b > 0), so the root is found by bisection on ln gamma.
#include "core/markers/response.h"

#include <algorithm>
#include <cmath>

#include "core/markers/edge_model.h"

namespace mct {

using namespace edge_internal;

bool ResponseEstimateOptions::Check(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  std::string edge_why;
  if (!edge_lines.Check(&edge_why)) return fail("edge_lines invalid");
  if (!(min_gamma >= 0.2 && max_gamma <= 5.0 && min_gamma < 1.0 && max_gamma > 1.0))
    return fail("need 0.2 <= min_gamma < 1 < max_gamma <= 5");
  if (!(tolerance > 0.0 && tolerance < 0.1)) return fail("tolerance must be in (0, 0.1)");
  if (min_samples < 3) return fail("min_samples must be >= 3");
  if (max_markers < 1) return fail("max_markers must be >= 1");
  if (patch_margin_px < 4) return fail("patch_margin_px must be >= 4");
  if (!(max_model_excess_px > 0.0)) return fail("max_model_excess_px must be > 0");
  if (!(max_relative_se > 0.0)) return fail("max_relative_se must be > 0");
  if (!(min_departure >= 0.0 && min_departure < 0.5))
    return fail("min_departure must be in [0, 0.5)");
  return true;
}

cv::Mat ResponseLut8(double gamma) {
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i)
    lut.at<unsigned char>(i) =
        cv::saturate_cast<unsigned char>(std::lround(LinearFromRecorded(i, gamma)));
  return lut;
}

ResponseEstimator::ResponseEstimator(const ResponseEstimateOptions& options,
                                     std::vector<MarkerBits> bits)
    : options_(options), bits_(std::move(bits)) {}

void ResponseEstimator::Add(const cv::Mat& gray, const std::vector<MarkerObservation>& obs) {
  CV_Assert(gray.type() == CV_8UC1);
  for (const MarkerObservation& ob : obs) {
    if (static_cast<int>(patches_.size()) >= options_.max_markers) return;
    if (ob.id < 0 || ob.id >= static_cast<int>(bits_.size()) || bits_[ob.id].n == 0) continue;
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const Eigen::Vector2d& c : ob.corners) {
      x0 = std::min(x0, c.x()), y0 = std::min(y0, c.y());
      x1 = std::max(x1, c.x()), y1 = std::max(y1, c.y());
    }
    const int m = options_.patch_margin_px;
    const cv::Rect r(static_cast<int>(std::floor(x0)) - m, static_cast<int>(std::floor(y0)) - m,
                     static_cast<int>(std::ceil(x1 - x0)) + 2 * m + 1,
                     static_cast<int>(std::ceil(y1 - y0)) + 2 * m + 1);
    if (r.x < 0 || r.y < 0 || r.x + r.width > gray.cols || r.y + r.height > gray.rows) continue;
    Patch p;
    p.gray = gray(r).clone();
    p.id = ob.id;
    for (int i = 0; i < 4; ++i) p.corners[i] = ob.corners[i] - Eigen::Vector2d(r.x, r.y);
    patches_.push_back(std::move(p));
  }
}

double ResponseEstimator::PooledBias(double gamma, int* samples, int* markers_used) const {
  EdgeLineOptions o = options_.edge_lines;
  o.response_lut.clear();
  o.response_gamma = gamma;
  o.correct_tone_bias = false;  // the corners at this response, not corrected per marker
  EdgeLineScratch sc;
  sc.Reserve(o);
  const int m = 2 * static_cast<int>(std::lround(o.search_half_width_px / o.profile_step_px)) + 1;
  pooled_.clear();
  int used = 0;
  for (const Patch& p : patches_) {
    const MarkerBits& bits = bits_[p.id];
    std::array<Eigen::Vector2d, 4> c = p.corners;
    if (!RefineCornersEdgeLines(p.gray, nullptr, &bits, o, &sc, &c)) continue;
    double sigma =
        sc.last_sigma > 0.0 ? sc.last_sigma : EstimateSigma(sc, 0xFu, m, o.profile_step_px);
    if (!(sigma > 0.0)) sigma = 1.0;  // as the per-marker correction does
    const float* lut = ResponseTable(o, &sc);
    if (SampleBorderWidths(p.gray, bits, c, sc.last_polarity, sigma, sc.last_tau, o, &sc, lut,
                           options_.max_model_excess_px) == 0)
      continue;
    float thr = 0.0f;
    for (float t : sc.last_threshold) thr += 0.25f * t;
    double unused = 0.0;
    BorderWidthBias(bits, thr, o.profile_step_px, &sc, &unused);  // fills sc.levels
    if (sc.levels.empty()) continue;
    // An inverted print's border is the bright bar: a curve widens it where it narrows a dark
    // one, so its b has the other sign for the same curve.
    if (sc.last_polarity < 0)
      for (float& b : sc.levels) b = -b;
    pooled_.insert(pooled_.end(), sc.levels.begin(), sc.levels.end());
    ++used;
  }
  if (samples) *samples = static_cast<int>(pooled_.size());
  if (markers_used) *markers_used = used;
  if (pooled_.empty()) return 0.0;
  return Median(pooled_);
}

// The root of the pooled b in gamma. Brackets from gamma 1 (most cameras are near it) in steps of
// 0.2 in ln gamma towards the sign of b1 = b at 1 (b > 0: crossings in the dark, under-
// linearised), then bisects. The far end of the interval can have no samples at all (a strongly
// over-linearised marker fails to refine).
bool ResponseEstimator::Root(double b1, double* gamma, std::string* why) const {
  const double dir = b1 > 0.0 ? 1.0 : -1.0, step = 0.2;
  double near = 0.0, far = 0.0;
  for (;;) {
    far = std::clamp(near + dir * step, std::log(options_.min_gamma), std::log(options_.max_gamma));
    if (far == near) {
      *why = "the border width does not change sign within the gamma interval";
      return false;
    }
    int k = 0;
    const double b = PooledBias(std::exp(far), &k, nullptr);
    if (k < options_.min_samples) {
      *why = "too few border samples near gamma " + std::to_string(std::exp(far));
      return false;
    }
    if ((b > 0.0) != (b1 > 0.0)) break;
    near = far;
  }
  double lo = std::min(near, far), hi = std::max(near, far);
  while (hi - lo > options_.tolerance) {
    const double mid = 0.5 * (lo + hi);
    (PooledBias(std::exp(mid), nullptr, nullptr) > 0.0 ? lo : hi) = mid;
  }
  *gamma = std::exp(0.5 * (lo + hi));
  return true;
}

// Standard error of the root: the median's (1.2533 sigma / sqrt(n), sigma from the samples' MAD)
// through the slope of b in ln gamma, n the markers: a marker's samples share its blur, pixel
// phase and quad (counted per sample it came out 0.3-1 % where the estimates of cameras with
// 18-24 markers were 3-5 % off, sim rig at 1.3 m, sigma 1 px). pooled_ must hold the samples at
// gamma.
double ResponseEstimator::StandardError(double gamma, int markers) const {
  const float med = Median(pooled_);
  for (float& v : pooled_) v = std::abs(v - med);
  const double spread = 1.4826 * Median(pooled_);
  const double h = 0.05;
  const double slope = (PooledBias(gamma * std::exp(h), nullptr, nullptr) -
                        PooledBias(gamma * std::exp(-h), nullptr, nullptr)) /
                       (2.0 * h);  // db / d ln gamma
  const double se_b = 1.2533 * spread / std::sqrt(std::max(1, markers));
  return slope < 0.0 ? gamma * se_b / -slope : INFINITY;
}

ResponseEstimateSummary ResponseEstimator::Estimate() const {
  ResponseEstimateSummary s;
  s.markers = markers();
  int n = 0;
  s.bias_linear_px = PooledBias(1.0, &n, nullptr);
  if (n < options_.min_samples) {
    s.why = "too few border samples (" + std::to_string(n) + " < " +
            std::to_string(options_.min_samples) + ")";
    return s;
  }
  if (!Root(s.bias_linear_px, &s.gamma, &s.why)) return s;
  PooledBias(s.gamma, &s.samples, &s.markers_used);
  s.gamma_se = StandardError(s.gamma, s.markers_used);
  s.ok = s.samples >= options_.min_samples && s.gamma_se <= options_.max_relative_se * s.gamma;
  s.estimate = s.gamma;
  if (s.ok && (std::abs(s.gamma - 1.0) <= options_.min_departure * s.gamma ||
               std::abs(s.gamma - 1.0) <= 3.0 * s.gamma_se)) {
    s.linear = true;
    s.gamma = 1.0;
  }
  if (s.samples < options_.min_samples)
    s.why = "too few border samples at the estimate";
  else if (!s.ok)
    s.why = "undetermined: gamma " + std::to_string(s.gamma) + " +- " + std::to_string(s.gamma_se);
  return s;
}

}  // namespace mct
