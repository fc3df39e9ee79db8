// Whole-marker model fit (model_fit.h). The model is rendered on a sub-pixel grid: each sub-pixel
// is the print's white fraction over its footprint (a box in module coordinates), the grid is
// blurred by the Gaussian and averaged back to pixels, so pixel integration is exact and sigma is
// the optics' blur alone. Levels enter linearly and are solved in closed form at every step
// (variable projection); corners and sigma by Levenberg-Marquardt with analytic coverage
// derivatives (blurred like the coverage) and a numerical one for sigma, first on the pixel grid,
// then on sub-pixels. psf_shape adds a second Gaussian, one more linear level.
#include "core/markers/model_fit.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/markers/edge_model.h"

namespace mct {
namespace model_fit_internal {  // named: the unity build shares anonymous namespaces

constexpr int kParams = 9;            // 8 corner coordinates, sigma
constexpr int kPlanes = 10;           // coverage, its 8 corner derivatives, (after blur) sigma's
constexpr double kCornerStep = 1e-3;  // px, for the homography's derivatives
constexpr int kMaxLevels = 3;         // black and up to two contrasts
// Fixed capacity, dynamic size: the normal equations need no heap.
using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kParams + kMaxLevels,
                           kParams + kMaxLevels>;
using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kParams + kMaxLevels, 1>;

struct Grid {
  int x0 = 0, y0 = 0, w = 0, h = 0;  // pixels
  int s = 2;                         // sub-pixels per pixel side
  int n = 4;                         // bits per side
  // Each sub-pixel's centre in ideal (undistorted) pixels, x y interleaved: the model's
  // homography holds there, not across a distorted image.
  const std::vector<double>* ideal = nullptr;
  int ux0 = 0, uy0 = 0, ux1 = 0, uy1 = 0;  // bounding box of the pixels in use, [0, 1)
  // PSF components: Gaussians of sigma x kappa[k] (kappa[0] = 1), each with its own linear level
  // (MarkerModelFitOptions::psf_shape): their weights give the blur's shape.
  int components = 1;
  double kappa[2] = {1.0, 0.5};
};

Eigen::Matrix3d ModuleFromPixel(const std::array<Eigen::Vector2d, 4>& c, int n) {
  const Eigen::Matrix3d unit_from_pixel = edge_internal::SquareToQuad(c).inverse();
  return Eigen::DiagonalMatrix<double, 3>(n + 2.0, n + 2.0, 1.0) * unit_from_pixel;
}

// The print at module cell (iu, iv): 1 white (quiet zone, white bits), 0 border-coloured.
inline float Cell(const MarkerBits& bits, int iu, int iv) {
  const int N = bits.n + 2;
  if (iu < 0 || iv < 0 || iu >= N || iv >= N) return 1.0f;
  if (iu == 0 || iv == 0 || iu == N - 1 || iv == N - 1) return 0.0f;
  return bits.BorderColoured(iv - 1, iu - 1) ? 0.0f : 1.0f;
}

// Weights of cells i-1, i, i+1 of a box [x - h, x + h] (h < 0.5) and their derivatives in x.
inline void BoxWeights(double x, double h, int* i, double w[3], double dw[3]) {
  *i = static_cast<int>(std::floor(x));
  const double f = x - *i, inv = 0.5 / h;
  const double l = h - f, r = f + h - 1.0;
  w[0] = l > 0 ? l * inv : 0.0;
  w[2] = r > 0 ? r * inv : 0.0;
  w[1] = 1.0 - w[0] - w[2];
  dw[0] = l > 0 ? -inv : 0.0;
  dw[2] = r > 0 ? inv : 0.0;
  dw[1] = -dw[0] - dw[2];
}

// White fraction of the box around (U, V) and its gradient.
inline float Coverage(const MarkerBits& bits, double U, double V, double h, double* gu,
                      double* gv) {
  int iu, iv;
  double wu[3], dwu[3], wv[3], dwv[3];
  BoxWeights(U, h, &iu, wu, dwu);
  BoxWeights(V, h, &iv, wv, dwv);
  double val = 0.0;
  *gu = *gv = 0.0;
  for (int b = 0; b < 3; ++b) {
    if (wv[b] == 0.0 && dwv[b] == 0.0) continue;
    for (int a = 0; a < 3; ++a) {
      const float c = Cell(bits, iu + a - 1, iv + b - 1);
      if (c == 0.0f) continue;
      val += wu[a] * wv[b];
      *gu += dwu[a] * wv[b];
      *gv += wu[a] * dwv[b];
    }
  }
  return static_cast<float>(val);
}

// Renders the model's white fraction per pixel (plane 0 of sc->pixel) and, with derivs, its
// derivatives in the 8 corner coordinates (planes 1-8) and sigma (plane 9).
void Render(const Grid& g, const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& c,
            double sigma, bool derivs, MarkerModelFitScratch* sc) {
  // Only the pixels in use are read: the model is rendered over their box and the blur's reach.
  const int reach = static_cast<int>(std::ceil(3.5 * sigma)) + 1;
  const int rx0 = std::max(0, g.ux0 - reach), ry0 = std::max(0, g.uy0 - reach);
  const int rw = std::min(g.w, g.ux1 + reach) - rx0, rh = std::min(g.h, g.uy1 + reach) - ry0;
  const int sw = rw * g.s, sh = rh * g.s, sub = sw * sh, pix = g.w * g.h, stride = g.w * g.s;
  const int planes = derivs ? kPlanes : 1;
  sc->cover.resize(static_cast<size_t>(sub) * kPlanes);
  sc->pixel.resize(static_cast<size_t>(pix) * kPlanes * g.components);
  const Eigen::Matrix3d M = ModuleFromPixel(c, bits.n);
  std::array<Eigen::Matrix3d, 8> dM;
  if (derivs)
    for (int j = 0; j < 8; ++j) {
      auto cj = c;
      cj[j / 2][j % 2] += kCornerStep;
      dM[j] = (ModuleFromPixel(cj, bits.n) - M) / kCornerStep;
    }
  const double side = 0.25 * ((c[1] - c[0]).norm() + (c[2] - c[1]).norm() + (c[3] - c[2]).norm() +
                              (c[0] - c[3]).norm());
  const double h = std::min(0.45, 0.5 / g.s * (bits.n + 2) / std::max(side, 1.0));
  float* cov = sc->cover.data();
  const double* ideal = g.ideal->data();
  for (int k = 0; k < sh; ++k) {
    const double* row = ideal + 2 * (static_cast<size_t>(ry0 * g.s + k) * stride + rx0 * g.s);
    for (int i = 0; i < sw; ++i) {
      const double x = row[2 * i], y = row[2 * i + 1];
      const Eigen::Vector3d q = M * Eigen::Vector3d(x, y, 1.0);
      const double U = q.x() / q.z(), V = q.y() / q.z();
      double gu = 0.0, gv = 0.0;
      const int idx = k * sw + i;
      // Far outside (or past the horizon of a degenerate trial step): the quiet zone's white.
      cov[idx] = std::abs(U) < 1e4 && std::abs(V) < 1e4 ? Coverage(bits, U, V, h, &gu, &gv) : 1.0f;
      if (!derivs || (gu == 0.0 && gv == 0.0)) {
        if (derivs)
          for (int j = 0; j < 8; ++j) cov[(1 + j) * sub + idx] = 0.0f;
        continue;
      }
      for (int j = 0; j < 8; ++j) {  // d(U, V) / d corner coordinate j, quotient rule
        const Eigen::Vector3d dq = dM[j] * Eigen::Vector3d(x, y, 1.0);
        const double dU = (dq.x() - U * dq.z()) / q.z(), dV = (dq.y() - V * dq.z()) / q.z();
        cov[(1 + j) * sub + idx] = static_cast<float>(gu * dU + gv * dV);
      }
    }
  }
  const cv::Rect box(rx0, ry0, rw, rh);
  auto blur_down = [&](int plane_in, int plane_out, double sig_px) {
    const double sig = sig_px * g.s;
    const int ks = 2 * static_cast<int>(std::ceil(3.5 * sig)) + 1;
    cv::Mat in(sh, sw, CV_32F, cov + static_cast<size_t>(plane_in) * sub);
    cv::GaussianBlur(in, sc->tmp_a, cv::Size(ks, ks), sig, sig, cv::BORDER_REPLICATE);
    cv::Mat out =
        cv::Mat(g.h, g.w, CV_32F, sc->pixel.data() + static_cast<size_t>(plane_out) * pix)(box);
    if (g.s == 1)
      sc->tmp_a.copyTo(out);
    else
      cv::resize(sc->tmp_a, out, out.size(), 0, 0, cv::INTER_AREA);  // in place: size, type match
  };
  for (int k = 0; k < g.components; ++k) {
    const double sk = sigma * g.kappa[k];
    for (int p = 0; p < std::min(planes, 9); ++p) blur_down(p, k * kPlanes + p, sk);
    if (!derivs) continue;
    // sigma: a forward difference of the blurred coverage
    const double ds = std::max(1e-3, 0.01 * sigma);
    const int p9 = k * kPlanes + 9, p0 = k * kPlanes;
    blur_down(0, p9, (sigma + ds) * g.kappa[k]);
    for (int y = ry0; y < ry0 + rh; ++y) {
      float* d9 = sc->pixel.data() + p9 * static_cast<size_t>(pix) + y * g.w;
      const float* d0 = sc->pixel.data() + p0 * static_cast<size_t>(pix) + y * g.w;
      for (int x = rx0; x < rx0 + rw; ++x) d9[x] = static_cast<float>((d9[x] - d0[x]) / ds);
    }
  }
}

// The linear levels: black and one contrast per PSF component.
struct Levels {
  int n = 2;
  double v[3] = {0, 0, 0};  // black, contrast of component 0, (of component 1)
  double Model(const MarkerModelFitScratch& sc, int pix, int i) const {
    double m = v[0];
    for (int k = 1; k < n; ++k)
      m += v[k] * sc.pixel[static_cast<size_t>(k - 1) * kPlanes * pix + i];
    return m;
  }
  double Contrast() const { return n == 2 ? v[1] : v[1] + v[2]; }
};

// Levels by least squares over the used pixels; returns the sum of squared residuals.
double SolveLevels(const MarkerModelFitScratch& sc, const Grid& g, Levels* L) {
  const int pix = g.w * g.h;
  L->n = 1 + g.components;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int used = 0;
  for (int i = 0; i < pix; ++i) {
    if (!sc.used[i]) continue;
    Eigen::Vector3d a(1.0, sc.pixel[i], g.components > 1 ? sc.pixel[kPlanes * pix + i] : 0.0);
    A += a * a.transpose();
    b += a * sc.image[i];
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
  double ssr = 0;
  for (int i = 0; i < pix; ++i) {
    if (!sc.used[i]) continue;
    const double r = sc.image[i] - L->Model(sc, pix, i);
    ssr += r * r;
  }
  return ssr;
}

// Ideal pixels: K of the camera applied to the undistorted normalised point (the identity
// without a camera).
bool IdealFromRaw(const Camera* cam, const Eigen::Vector2d& raw, Eigen::Vector2d* ideal) {
  if (!cam) {
    *ideal = raw;
    return true;
  }
  Eigen::Vector2d xy;
  if (!Unproject(*cam, raw, &xy)) return false;
  *ideal = {cam->params[0] * xy.x() + cam->params[2], cam->params[1] * xy.y() + cam->params[3]};
  return true;
}

bool RawFromIdeal(const Camera* cam, const Eigen::Vector2d& ideal, Eigen::Vector2d* raw) {
  if (!cam) {
    *raw = ideal;
    return true;
  }
  const Eigen::Vector3d p((ideal.x() - cam->params[2]) / cam->params[0],
                          (ideal.y() - cam->params[3]) / cam->params[1], 1.0);
  return Project(*cam, p, raw);
}

constexpr int kNodeStep = 2;  // px between the undistortion's nodes

// The undistortion at nodes every kNodeStep px over g's region (from its top-left pixel's
// corner); bilinear between them: its curvature over 2 px is ~1e-3 px on the rigs' lenses.
bool IdealNodes(const Camera* cam, const Grid& g, std::vector<Eigen::Vector2d>* nodes, int* nx) {
  *nx = g.w / kNodeStep + 2;
  const int ny = g.h / kNodeStep + 2;
  nodes->resize(static_cast<size_t>(*nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < *nx; ++i)
      if (!IdealFromRaw(cam,
                        Eigen::Vector2d(g.x0 - 0.5 + i * kNodeStep, g.y0 - 0.5 + j * kNodeStep),
                        &(*nodes)[j * *nx + i]))
        return false;
  return true;
}

// The ideal position of the point (x, y) px from the region's top-left pixel corner.
Eigen::Vector2d IdealAt(const std::vector<Eigen::Vector2d>& nodes, int nx, double x, double y) {
  const int ny = static_cast<int>(nodes.size()) / nx;
  const double u = x / kNodeStep, v = y / kNodeStep;
  const int i = std::min(static_cast<int>(u), nx - 2), j = std::min(static_cast<int>(v), ny - 2);
  const double fx = u - i, fy = v - j;
  const Eigen::Vector2d& a = nodes[j * nx + i];
  const Eigen::Vector2d& b = nodes[j * nx + i + 1];
  const Eigen::Vector2d& c = nodes[(j + 1) * nx + i];
  const Eigen::Vector2d& d = nodes[(j + 1) * nx + i + 1];
  return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d);
}

// Every sub-pixel centre of g (at its g.s) in ideal pixels.
void IdealGrid(const Grid& g, const std::vector<Eigen::Vector2d>& nodes, int nx,
               std::vector<double>* out) {
  const int sw = g.w * g.s, sh = g.h * g.s;
  out->resize(2 * static_cast<size_t>(sw) * sh);
  for (int k = 0; k < sh; ++k)
    for (int i = 0; i < sw; ++i) {
      const Eigen::Vector2d p = IdealAt(nodes, nx, (i + 0.5) / g.s, (k + 0.5) / g.s);
      (*out)[2 * (k * sw + i)] = p.x();
      (*out)[2 * (k * sw + i) + 1] = p.y();
    }
}

// Levenberg-Marquardt over the corners c (ideal px) and sigma on g's pixels in use.
MarkerModelFitSummary Solve(const Grid& g, const MarkerBits& bits, const MarkerModelFitOptions& o,
                            MarkerModelFitScratch* sc, std::array<Eigen::Vector2d, 4>* c_io,
                            double* sigma_io) {
  std::array<Eigen::Vector2d, 4>& c = *c_io;
  double& sigma = *sigma_io;
  const int pix = g.w * g.h;
  double lambda = 1e-3;
  Levels L;
  Render(g, bits, c, sigma, true, sc);
  double cost = SolveLevels(*sc, g, &L);
  MarkerModelFitSummary s;
  const int nl = 1 + g.components, nt = kParams + nl;
  for (s.iterations = 0; s.iterations < o.max_iterations; ++s.iterations) {
    // Kaufman's variable projection: the Jacobian's columns without their part along the levels'
    // basis {1, A_k}, which the closed-form levels absorb (without it the blur's column, much of
    // which is a contrast change, steps ~4x too short).
    MatN G = MatN::Zero(nt, nt);
    VecN Gr = VecN::Zero(nt);
    VecN J(nt);
    for (int i = 0; i < pix; ++i) {
      if (!sc->used[i]) continue;
      for (int j = 0; j < kParams; ++j) {
        double v = 0.0;
        for (int k = 0; k < g.components; ++k)
          v += L.v[1 + k] * sc->pixel[(static_cast<size_t>(k) * kPlanes + 1 + j) * pix + i];
        J(j) = v;
      }
      J(kParams) = 1.0;
      for (int k = 0; k < g.components; ++k)
        J(kParams + 1 + k) = sc->pixel[static_cast<size_t>(k) * kPlanes * pix + i];
      const double r = sc->image[i] - L.Model(*sc, pix, i);
      G.selfadjointView<Eigen::Lower>().rankUpdate(J);
      Gr += J * r;
    }
    G = G.selfadjointView<Eigen::Lower>();
    // Schur complement of the levels' block: the projected normal equations.
    const MatN Gll_inv = G.bottomRightCorner(nl, nl).inverse();
    const MatN Gpl = G.topRightCorner(kParams, nl);
    const Eigen::Matrix<double, kParams, kParams> JtJ =
        G.topLeftCorner(kParams, kParams) - Gpl * Gll_inv * Gpl.transpose();
    const Eigen::Matrix<double, kParams, 1> Jtr = Gr.head(kParams) - Gpl * Gll_inv * Gr.tail(nl);
    bool stepped = false;
    const double cost_before = cost;
    Eigen::Matrix<double, kParams, 1> d;
    for (int tries = 0; tries < 8 && !stepped; ++tries) {
      Eigen::Matrix<double, kParams, kParams> A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-9);
      d = A.ldlt().solve(Jtr);
      std::array<Eigen::Vector2d, 4> ct = c;
      for (int j = 0; j < 8; ++j) ct[j / 2][j % 2] += d(j);
      const double st = std::clamp(sigma + d(8), o.min_sigma_px, o.max_sigma_px);
      Render(g, bits, ct, st, false, sc);
      Levels Lt;
      const double cost_t = SolveLevels(*sc, g, &Lt);
      if (cost_t <= cost) {
        c = ct;
        sigma = st;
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
    if (d.head<8>().cwiseAbs().maxCoeff() < 2e-4 || cost_before - cost < 1e-5 * cost) {
      s.converged = true;
      break;
    }
    // The derivatives at the accepted trial (its plane 0 is rendered the same, so L still holds).
    Render(g, bits, c, sigma, true, sc);
  }
  s.sigma_px = sigma;
  s.black = L.v[0];
  s.contrast = L.Contrast();
  s.narrow_weight = g.components > 1 ? L.v[2] / L.Contrast() : 0.0;
  for (int i = 0; i < pix; ++i) s.pixels += sc->used[i];
  s.rms = std::sqrt(cost / std::max(1, s.pixels));
  return s;
}

// The region: the quad with the fitted quiet zone and the widest blur's reach; false if it
// leaves the image.
bool RegionOf(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& start,
              const MarkerBits& bits, const MarkerModelFitOptions& o, Grid* out) {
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
  const double pad = 3.5 * o.max_sigma_px + o.max_shift_px + 2.0;
  Grid& g = *out;
  g.n = bits.n;
  g.components = o.psf_shape ? 2 : 1;
  g.kappa[1] = o.psf_narrow;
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
  if (!(max_shift_px > 0.0)) return fail("max_shift_px must be > 0");
  if (!(psf_narrow > 0.0 && psf_narrow < 1.0)) return fail("psf_narrow must be in (0, 1)");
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
  if (!RegionOf(gray, start, bits, o, &g)) return false;
  const double q_fit = 0.5 * o.quiet_zone_modules;
  const int N = bits.n + 2;
  const int pix = g.w * g.h;
  int nx = 0;
  if (!IdealNodes(camera, g, &sc->nodes, &nx)) return false;
  std::array<Eigen::Vector2d, 4> c;  // the fit's corners, ideal pixels
  for (int k = 0; k < 4; ++k)
    if (!IdealFromRaw(camera, start[k], &c[k])) return false;
  const Eigen::Matrix3d M0i = ModuleFromPixel(c, bits.n);
  sc->image.resize(pix);
  sc->used.assign(pix, 0);
  int used = 0;
  for (int y = 0; y < g.h; ++y) {
    const unsigned char* row = gray.ptr<unsigned char>(g.y0 + y) + g.x0;
    for (int x = 0; x < g.w; ++x) {
      sc->image[y * g.w + x] = lut ? lut[row[x]] : static_cast<float>(row[x]);
      const Eigen::Vector2d centre = IdealAt(sc->nodes, nx, x + 0.5, y + 0.5);
      const Eigen::Vector3d q = M0i * Eigen::Vector3d(centre.x(), centre.y(), 1.0);
      const double U = q.x() / q.z(), V = q.y() / q.z();
      if (U >= -q_fit && V >= -q_fit && U <= N + q_fit && V <= N + q_fit) {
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
  double sigma = o.start_sigma_px;
  g.s = 1;
  g.ideal = &sc->ideal_pixels;
  IdealGrid(g, sc->nodes, nx, &sc->ideal_pixels);
  MarkerModelFitSummary s = Solve(g, bits, o, sc, &c, &sigma);
  if (s.converged && o.supersample > 1 && sigma < o.supersample_below_sigma_px) {
    Grid fine = g;
    fine.s = o.supersample;
    fine.ideal = &sc->ideal;
    IdealGrid(fine, sc->nodes, nx, &sc->ideal);
    const int first = s.iterations;
    s = Solve(fine, bits, o, sc, &c, &sigma);
    s.iterations += first;
  }
  if (summary) *summary = s;
  if (!s.converged || std::abs(s.contrast) < o.min_contrast) return false;
  std::array<Eigen::Vector2d, 4> out;
  for (int k = 0; k < 4; ++k) {
    if (!RawFromIdeal(camera, c[k], &out[k])) return false;
    if ((out[k] - start[k]).norm() > o.max_shift_px) return false;
  }
  *corners = out;
  return true;
}

}  // namespace mct
