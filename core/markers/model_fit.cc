// Whole-marker model fit (model_fit.h), the solver; the model is rendered by
// model_fit_render.cc. Levels enter linearly and are solved in closed form at every step
// (variable projection); corners, sigma, (psf_shape) the second Gaussian's width ratio kappa,
// (psf_oriented) the covariance's elongation and (fit_response) the response's exponent by
// Levenberg-Marquardt, first on the pixel grid, then on sub-pixels.
#include "core/markers/model_fit.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "core/markers/model_fit_internal.h"

namespace mct {
namespace model_fit_internal {
// Fixed capacity, dynamic size: the normal equations need no heap.
using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kParams + kMaxLevels,
                           kParams + kMaxLevels>;
using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kParams + kMaxLevels, 1>;

// The levels: black and one contrast per PSF component, linear in the light; with g.response
// the recorded grey is that light through the response, 255 (light / 255)^(1 / gamma).
struct Levels {
  int n = 2;
  double v[3] = {0, 0, 0};  // black, contrast of component 0, (of component 1)
  double gamma = 1.0;       // the response's exponent (1: linear)
  double Model(const MarkerModelFitScratch& sc, int pix, int i) const {  // light
    double m = v[0];
    for (int k = 1; k < n; ++k)
      m += v[k] * sc.pixel[static_cast<size_t>(k - 1) * kPlanes * pix + i];
    return m;
  }
  double Contrast() const { return v[1]; }  // D (component 1) has no net mass
};

// Grey: light (and recorded grey) below is taken as this (the power's slope at 0 is infinite).
constexpr double kMinLight = 0.5;

// The recorded grey of light u, and its derivative in u.
inline double Recorded(double u, double gamma, double* slope) {
  const double x = std::max(u, kMinLight) / 255.0, y = 255.0 * std::pow(x, 1.0 / gamma);
  *slope = y / (gamma * std::max(u, kMinLight));
  return y;
}

// Levels by least squares over the used pixels; returns the sum of squared residuals (of the
// recorded grey). With g.response, at L->gamma: least squares of the light the pixels say,
// weighted by the response's slope there (to first order the recorded grey's).
double SolveLevels(const MarkerModelFitScratch& sc, const Grid& g, Levels* L) {
  const int pix = g.w * g.h;
  L->n = 1 + g.components;
  const double gamma = g.response ? L->gamma : 1.0;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int used = 0;
  for (int i = 0; i < pix; ++i) {
    if (!sc.used[i]) continue;
    Eigen::Vector3d a(1.0, sc.pixel[i], g.components > 1 ? sc.pixel[kPlanes * pix + i] : 0.0);
    double z = sc.image[i], w = 1.0;
    if (g.response) {  // the light the pixel says, and the response's slope there: y / (gamma z)
      const double y = std::max(static_cast<double>(sc.image[i]), kMinLight);
      z = 255.0 * std::exp(gamma * sc.log_image[i]);
      w = y / (gamma * z);
      w *= w;
    }
    A += w * a * a.transpose();
    b += w * a * z;
    ++used;
  }
  const int n = L->n;
  const MatN An = A.topLeftCorner(n, n);
  Eigen::LDLT<MatN> ldlt(An);
  if (used < 8 || ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) {
    *L = Levels();
    return 1e300;
  }
  const VecN x = ldlt.solve(b.head(n));
  for (int k = 0; k < n; ++k) L->v[k] = x(k);
  L->gamma = gamma;
  double ssr = 0, slope;
  for (int i = 0; i < pix; ++i) {
    if (!sc.used[i]) continue;
    const double u = L->Model(sc, pix, i);
    const double r = sc.image[i] - (g.response ? Recorded(u, gamma, &slope) : u);
    ssr += r * r;
  }
  return ssr;
}

// Levenberg-Marquardt over the corners c (ideal px), the PSF (sigma; kappa with psf_shape; a, b
// when g.oriented) and the response's exponent (g.response) on g's pixels in use.
MarkerModelFitSummary Solve(const Grid& g, const MarkerBits& bits, const MarkerModelFitOptions& o,
                            MarkerModelFitScratch* sc, std::array<Eigen::Vector2d, 4>* c_io,
                            Psf* psf_io, double* gamma_io) {
  std::array<Eigen::Vector2d, 4>& c = *c_io;
  Psf& psf = *psf_io;
  psf = ClampPsf(g, psf);
  const int pix = g.w * g.h;
  double lambda = 1e-3;
  Levels L;
  L.gamma = *gamma_io;
  Render(g, bits, c, psf, true, sc);
  double cost = SolveLevels(*sc, g, &L);
  MarkerModelFitSummary s;
  // The parameters' planes: corners 1-8, sigma 9, then kappa 10 and a, b 11, 12 when fitted.
  int plane_of[kParams], np = 0;
  for (int p = 1; p <= 9; ++p) plane_of[np++] = p;
  const int i_kappa = g.components > 1 ? np : -1;
  if (i_kappa >= 0) plane_of[np++] = 10;
  const int i_a = g.oriented ? np : -1;
  if (i_a >= 0) plane_of[np++] = 11, plane_of[np++] = 12;
  const int i_gamma = g.response ? np++ : -1;  // no plane: its derivative is the response's
  const int nl = 1 + g.components, nt = np + nl;
  auto plane = [&](int component, int p) {
    return sc->pixel.data() + (static_cast<size_t>(component) * kPlanes + p) * pix;
  };
  for (s.iterations = 0; s.iterations < o.max_iterations; ++s.iterations) {
    // Kaufman's variable projection: the Jacobian's columns without their part along the levels'
    // basis {1, A_k}, which the closed-form levels absorb (without it the blur's column, much of
    // which is a contrast change, steps ~4x too short).
    MatN G = MatN::Zero(nt, nt);
    VecN Gr = VecN::Zero(nt);
    VecN J(nt);
    for (int i = 0; i < pix; ++i) {
      if (!sc->used[i]) continue;
      // The light's derivatives, through the response's slope to the recorded grey's.
      const double u = L.Model(*sc, pix, i);
      double slope = 1.0, y = u;
      if (g.response) y = Recorded(u, L.gamma, &slope);
      for (int j = 0; j < np; ++j) {
        if (j == i_gamma) {
          J(j) = -y * std::log(std::max(u, kMinLight) / 255.0) / (L.gamma * L.gamma);
          continue;
        }
        const int p = plane_of[j];
        double v = 0.0;
        for (int k = p == 10 ? 1 : 0; k < g.components; ++k) v += L.v[1 + k] * plane(k, p)[i];
        J(j) = slope * v;
      }
      J(np) = slope;
      for (int k = 0; k < g.components; ++k) J(np + 1 + k) = slope * plane(k, 0)[i];
      const double r = sc->image[i] - y;
      G.selfadjointView<Eigen::Lower>().rankUpdate(J);
      Gr += J * r;
    }
    G = G.selfadjointView<Eigen::Lower>();
    // Schur complement of the levels' block: the projected normal equations.
    const MatN Gll_inv = G.bottomRightCorner(nl, nl).inverse();
    const MatN Gpl = G.topRightCorner(np, nl);
    const MatN JtJ = G.topLeftCorner(np, np) - Gpl * Gll_inv * Gpl.transpose();
    const VecN Jtr = Gr.head(np) - Gpl * Gll_inv * Gr.tail(nl);
    bool stepped = false;
    const double cost_before = cost;
    VecN d(np);
    for (int tries = 0; tries < 8 && !stepped; ++tries) {
      MatN A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-9);
      d = A.ldlt().solve(Jtr);
      std::array<Eigen::Vector2d, 4> ct = c;
      for (int j = 0; j < 8; ++j) ct[j / 2][j % 2] += d(j);
      Psf pt = psf;
      pt.sigma += d(8);
      if (i_kappa >= 0) pt.kappa += d(i_kappa);
      if (i_a >= 0) pt.a += d(i_a), pt.b += d(i_a + 1);
      pt = ClampPsf(g, pt);
      Render(g, bits, ct, pt, false, sc);
      Levels Lt;
      Lt.gamma = i_gamma >= 0 ? std::clamp(L.gamma + d(i_gamma), kMinGamma, kMaxGamma) : L.gamma;
      const double cost_t = SolveLevels(*sc, g, &Lt);
      if (cost_t <= cost) {
        c = ct;
        psf = pt;
        cost = cost_t;
        L = Lt;
        lambda = std::max(1e-7, lambda / 3);
        stepped = true;
      } else {
        lambda *= 4;
      }
    }
    if (!stepped) {
      s.converged = true;  // no step lowers the cost: at the minimum (to float precision)
      break;
    }
    // Steps well below the corners' noise (~0.01 px), or a cost that no longer falls (steep views
    // under strong blur zig-zag along a flat valley at ~1e-3 px): the minimum.
    if (d.head(8).cwiseAbs().maxCoeff() < 2e-4 || cost_before - cost < 1e-5 * cost) {
      s.converged = true;
      break;
    }
    // The derivatives at the accepted trial (its plane 0 is rendered the same, so L still holds).
    Render(g, bits, c, psf, true, sc);
  }
  *gamma_io = L.gamma;
  s.response_gamma = L.gamma;
  s.sigma_px = psf.sigma;
  s.black = L.v[0];
  s.contrast = L.Contrast();
  if (g.components > 1) {
    // v1 G(sigma) + v2 D = (v1 - v2 / e) G(sigma) + (v2 / e) G(kappa sigma)
    const double kappa = psf.kappa, w_kappa = L.v[2] / ((kappa - 1.0) * L.v[1]);
    s.psf_width_ratio = std::max(kappa, 1.0 / kappa);
    s.psf_wide_weight = kappa > 1.0 ? w_kappa : 1.0 - w_kappa;
  }
  const double s2 = psf.sigma * psf.sigma, r = psf.Anisotropy();
  s.psf_elongation = std::sqrt((s2 + r) / std::max(1e-12, s2 - r));
  s.psf_major_axis_deg = r > 0.0 ? 0.5 * std::atan2(psf.b, psf.a) * 180.0 / M_PI : 0.0;
  for (int i = 0; i < pix; ++i) s.pixels += sc->used[i];
  s.rms = std::sqrt(cost / std::max(1, s.pixels));
  return s;
}

// How far the fit may move a corner from `start` (raw pixels): the start's modules, its mean
// side over n + 2, decide (MarkerModelFitOptions::small_module_px).
double MaxShiftPx(const std::array<Eigen::Vector2d, 4>& start, int n,
                  const MarkerModelFitOptions& o) {
  double side = 0.0;
  for (int k = 0; k < 4; ++k) side += 0.25 * (start[(k + 1) % 4] - start[k]).norm();
  return side / (n + 2) < o.small_module_px ? o.small_module_max_shift_px : o.max_shift_px;
}

// The region: the quad with the fitted quiet zone, the widest blur's reach and the largest move;
// false if it leaves the image.
bool RegionOf(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& start,
              const MarkerBits& bits, const MarkerModelFitOptions& o, double max_shift, Grid* out) {
  const Eigen::Matrix3d M0 = ModuleFromPixel(start, bits.n);
  const Eigen::Matrix3d P0 = M0.inverse();
  const double q_fit = 0.5 * o.quiet_zone_modules;
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  const int N = bits.n + 2;
  int positive = 0;
  for (const Eigen::Vector2d& m :
       {Eigen::Vector2d(-q_fit, -q_fit), Eigen::Vector2d(N + q_fit, -q_fit),
        Eigen::Vector2d(N + q_fit, N + q_fit), Eigen::Vector2d(-q_fit, N + q_fit)}) {
    const Eigen::Vector3d p = P0 * Eigen::Vector3d(m.x(), m.y(), 1.0);
    if (!(p.z() > 0 || p.z() < 0)) return false;
    positive += p.z() > 0;
    xmin = std::min(xmin, p.x() / p.z());
    xmax = std::max(xmax, p.x() / p.z());
    ymin = std::min(ymin, p.y() / p.z());
    ymax = std::max(ymax, p.y() / p.z());
  }
  // The plane's horizon through the region (a degenerate quad): no homography to fit.
  if (positive != 0 && positive != 4) return false;
  if (!(std::isfinite(xmin) && std::isfinite(xmax) && std::isfinite(ymin) && std::isfinite(ymax)))
    return false;
  const double pad = 3.5 * o.max_sigma_px + max_shift + 2.0;
  Grid& g = *out;
  g.n = bits.n;
  g.components = o.psf_shape ? 2 : 1;
  g.min_kappa = o.min_psf_width_ratio;
  g.max_kappa = o.max_psf_width_ratio;
  g.response = o.fit_response;
  g.min_sigma = o.min_sigma_px;
  g.max_sigma = o.max_sigma_px;
  g.x0 = static_cast<int>(std::floor(xmin - pad));
  g.y0 = static_cast<int>(std::floor(ymin - pad));
  g.w = static_cast<int>(std::ceil(xmax + pad)) - g.x0 + 1;
  g.h = static_cast<int>(std::ceil(ymax + pad)) - g.y0 + 1;
  if (g.x0 < 0 || g.y0 < 0 || g.x0 + g.w > gray.cols || g.y0 + g.h > gray.rows) return false;
  return g.w <= 400 && g.h <= 400;  // larger markers: the edge lines suffice
}

}  // namespace model_fit_internal

using namespace model_fit_internal;

bool MarkerModelFitOptions::Check(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(quiet_zone_modules > 0.0 && quiet_zone_modules <= 4.0))
    return fail("quiet_zone_modules must be in (0, 4]");
  if (supersample < 1 || supersample > 8) return fail("supersample must be in 1..8");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(max_shift_px > 0.0 && small_module_max_shift_px > 0.0))
    return fail("max_shift_px and small_module_max_shift_px must be > 0");
  if (!(small_module_px >= 0.0)) return fail("small_module_px must be >= 0");
  if (!(min_psf_width_ratio > 0.05 && max_psf_width_ratio <= 10.0 &&
        min_psf_width_ratio < 1.0 - kKappaGap && max_psf_width_ratio > 1.0 + kKappaGap))
    return fail("psf width ratios: 0.05 < min < 1 < max <= 10 required");
  if (!(start_psf_width_ratio >= min_psf_width_ratio &&
        start_psf_width_ratio <= max_psf_width_ratio))
    return fail("start_psf_width_ratio must lie within [min, max]_psf_width_ratio");
  if (!(min_sigma_px > 0.0 && max_sigma_px > min_sigma_px))
    return fail("0 < min_sigma_px < max_sigma_px required");
  if (!(start_sigma_px >= min_sigma_px && start_sigma_px <= max_sigma_px))
    return fail("start_sigma_px must lie within [min_sigma_px, max_sigma_px]");
  return true;
}

bool FitMarkerModel(const cv::Mat& gray, const Camera* camera, const MarkerBits& bits,
                    const float* lut, const MarkerModelFitOptions& o, MarkerModelFitScratch* sc,
                    std::array<Eigen::Vector2d, 4>* corners, MarkerModelFitSummary* summary) {
  if (bits.n <= 0 || gray.type() != CV_8UC1) return false;
  const std::array<Eigen::Vector2d, 4> start = *corners;
  Grid g;
  const double max_shift = MaxShiftPx(start, bits.n, o);
  if (!RegionOf(gray, start, bits, o, max_shift, &g)) return false;
  const double q_fit = 0.5 * o.quiet_zone_modules;
  const int N = bits.n + 2;
  const int pix = g.w * g.h;
  int nx = 0;
  if (!IdealNodes(camera, g, &sc->nodes, &nx)) return false;
  std::array<Eigen::Vector2d, 4> c;  // the fit's corners, ideal pixels
  for (int k = 0; k < 4; ++k)
    if (!IdealFromRaw(camera, start[k], &c[k])) return false;
  const std::array<Eigen::Vector2d, 4> start_ideal = c;
  const Eigen::Matrix3d M0i = ModuleFromPixel(c, bits.n);
  sc->image.resize(pix);
  if (o.fit_response) sc->log_image.resize(pix);
  sc->used.assign(pix, 0);
  int used = 0;
  for (int y = 0; y < g.h; ++y) {
    const unsigned char* row = gray.ptr<unsigned char>(g.y0 + y) + g.x0;
    for (int x = 0; x < g.w; ++x) {
      const float grey = lut ? lut[row[x]] : static_cast<float>(row[x]);
      sc->image[y * g.w + x] = grey;
      if (o.fit_response)
        sc->log_image[y * g.w + x] =
            std::log(std::max(grey, static_cast<float>(kMinLight)) / 255.0f);
      const Eigen::Vector2d centre = IdealAt(sc->nodes, nx, x + 0.5, y + 0.5);
      const Eigen::Vector3d q = M0i * Eigen::Vector3d(centre.x(), centre.y(), 1.0);
      const double U = q.x() / q.z(), V = q.y() / q.z();
      // A saturated pixel (0 or 255) says only that the light was beyond the range: censored,
      // not a measurement the model could match (sharpening's overshoot, a bright print).
      const bool clipped = o.skip_saturated && (row[x] == 0 || row[x] == 255);
      if (!clipped && U >= -q_fit && V >= -q_fit && U <= N + q_fit && V <= N + q_fit) {
        sc->used[y * g.w + x] = 1;
        ++used;
      }
    }
  }
  if (used < 16) return false;
  g.ux0 = g.w, g.uy0 = g.h, g.ux1 = 0, g.uy1 = 0;
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x)
      if (sc->used[y * g.w + x]) {
        g.ux0 = std::min(g.ux0, x), g.ux1 = std::max(g.ux1, x + 1);
        g.uy0 = std::min(g.uy0, y), g.uy1 = std::max(g.uy1, y + 1);
      }

  // First on the pixel grid (pixel integration exact to the box in module coordinates, the
  // blur sampled per pixel), then, where the blur is narrower than a pixel or two, where a
  // pixel-spaced Gaussian is no longer one, on sub-pixels from there.
  g.s = 1;
  g.ideal = &sc->ideal_pixels;
  IdealGrid(g, sc->nodes, nx, &sc->ideal_pixels);
  Grid fine = g;
  fine.s = o.supersample;
  fine.ideal = &sc->ideal;
  bool fine_grid = false;  // sc->ideal holds fine's sub-pixel centres
  struct Fit {
    MarkerModelFitSummary s;
    std::array<Eigen::Vector2d, 4> c;
    Psf psf;
    double gamma = 1.0;  // fit_response: the response's exponent
  };
  auto pixel_fit = [&](double kappa0) {
    Fit f{{}, start_ideal, {o.start_sigma_px, kappa0, 0.0, 0.0}};
    f.s = Solve(g, bits, o, sc, &f.c, &f.psf, &f.gamma);
    return f;
  };
  auto fine_fit = [&](Fit* f) {
    const Psf& q = f->psf;  // the narrowest direction decides
    const double minor = std::sqrt(std::max(0.0, q.sigma * q.sigma - q.Anisotropy()));
    if (!f->s.converged || o.supersample <= 1 || minor >= o.supersample_below_sigma_px) return;
    if (!fine_grid) IdealGrid(fine, sc->nodes, nx, &sc->ideal), fine_grid = true;
    const int first = f->s.iterations;
    f->s = Solve(fine, bits, o, sc, &f->c, &f->psf, &f->gamma);
    f->s.iterations += first;
  };
  auto better = [](const Fit& a, const Fit& b) {  // a lower cost than b's
    return a.s.converged && (!b.s.converged || a.s.rms < b.s.rms);
  };
  Fit best = pixel_fit(o.start_psf_width_ratio);
  if (o.psf_shape) {
    // The shape's cost has a minimum on either side of kappa = 1 (a narrower or a wider second
    // Gaussian; measured: from 0.5 alone a sharpened print's fit stays narrow, 0.2 % too large),
    // so the pixel grid's fit also starts from the reciprocal ratio and the lower cost goes on
    // (taking both on to the sub-pixels changed the sizes by <= 0.01 % at twice the cost).
    const Fit other = pixel_fit(1.0 / o.start_psf_width_ratio);
    if (better(other, best)) best = other;
  }
  if (o.psf_oriented && best.s.converged) {
    // The elongation from the round PSF's fit on (a = b = 0 is no stationary point: the cost's
    // derivative there is that of the blur's spread along each direction).
    g.oriented = fine.oriented = true;
    const int first = best.s.iterations;
    best.s = Solve(g, bits, o, sc, &best.c, &best.psf, &best.gamma);
    best.s.iterations += first;
  }
  fine_fit(&best);
  const MarkerModelFitSummary& s = best.s;
  c = best.c;
  if (summary) *summary = s;
  if (!s.converged || std::abs(s.contrast) < o.min_contrast) return false;
  std::array<Eigen::Vector2d, 4> out;
  for (int k = 0; k < 4; ++k) {
    if (!RawFromIdeal(camera, c[k], &out[k])) return false;
    if ((out[k] - start[k]).norm() > max_shift) return false;
  }
  *corners = out;
  return true;
}

}  // namespace mct
