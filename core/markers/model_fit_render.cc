// The whole-marker model rendered (model_fit_internal.h): each sub-pixel is the print's white
// fraction over its footprint (a box in module coordinates), with its analytic derivatives in the
// corners; the planes are blurred by the PSF's components and averaged back to pixels, so pixel
// integration is exact and sigma is the optics' blur alone. Numerical derivatives for sigma and
// kappa. Also the grid of ideal (undistorted) pixel positions the homography holds on.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/markers/edge_model.h"
#include "core/markers/model_fit_internal.h"

namespace mct::model_fit_internal {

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

Psf ClampPsf(const Grid& g, Psf p) {
  p.sigma = std::clamp(p.sigma, g.min_sigma, g.max_sigma);
  p.kappa = ClampKappa(g, p.kappa);
  const double s2 = p.sigma * p.sigma, r = p.Anisotropy();
  const double r_max = std::min(s2 - g.min_sigma * g.min_sigma, g.max_sigma * g.max_sigma - s2);
  if (!g.oriented || !(r_max > 0.0)) {
    p.a = p.b = 0.0;
  } else if (r > r_max) {
    p.a *= r_max / r;
    p.b *= r_max / r;
  }
  return p;
}

// The spectrum (OpenCV's packed CCS) of the sampled Gaussian of covariance
// scale^2 (q.sigma^2 I + [[q.a, q.b], [q.b, -q.a]]) (sub-pixels), normalised to sum 1, out to 3.5
// standard deviations along its major axis, wrapped around the origin of an h x w plane.
void OrientedSpectrum(const Psf& q, double scale, int h, int w, cv::Mat* kernel, cv::Mat* spec) {
  const double s2 = scale * scale, v = q.sigma * q.sigma;
  const double cxx = s2 * (v + q.a), cyy = s2 * (v - q.a), cxy = s2 * q.b;
  const double det = cxx * cyy - cxy * cxy;
  const int half =
      std::min({static_cast<int>(std::ceil(3.5 * std::sqrt(s2 * (v + q.Anisotropy())))),
                (h - 1) / 2, (w - 1) / 2});
  kernel->create(h, w, CV_32F);
  kernel->setTo(0.0f);
  double sum = 0.0;
  for (int y = -half; y <= half; ++y)
    for (int x = -half; x <= half; ++x) {
      const double k = std::exp(-0.5 * (cyy * x * x - 2.0 * cxy * x * y + cxx * y * y) / det);
      kernel->at<float>((y + h) % h, (x + w) % w) = static_cast<float>(k);
      sum += k;
    }
  *kernel *= 1.0 / sum;
  cv::dft(*kernel, *spec);
}

// Renders the model's blurred white fraction per pixel (plane 0 of each component in
// sc->pixel) and, with derivs, its derivatives in the 8 corner coordinates (planes 1-8), sigma
// (9), kappa (10, component 1), a and b (11, 12; g.oriented).
void Render(const Grid& g, const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& c,
            const Psf& psf, bool derivs, MarkerModelFitScratch* sc) {
  const double sigma = psf.sigma, kappa = psf.kappa;
  const double da = AnisotropyStep(g);
  // Only the pixels in use are read: the model is rendered over their box and the blur's reach.
  const double major = std::sqrt(sigma * sigma + psf.Anisotropy() + (g.oriented ? da : 0.0));
  const double widest = major * (g.components > 1 ? std::max(1.0, kappa + kKappaStep) : 1.0);
  const int reach = static_cast<int>(std::ceil(3.5 * widest)) + 1;
  const int rx0 = std::max(0, g.ux0 - reach), ry0 = std::max(0, g.uy0 - reach);
  const int rw = std::min(g.w, g.ux1 + reach) - rx0, rh = std::min(g.h, g.uy1 + reach) - ry0;
  const int sw = rw * g.s, sh = rh * g.s, sub = sw * sh, pix = g.w * g.h, stride = g.w * g.s;
  sc->cover.resize(static_cast<size_t>(sub) * kCoverPlanes);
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
  auto plane = [&](int component, int p) {
    return sc->pixel.data() + (static_cast<size_t>(component) * kPlanes + p) * pix;
  };
  // A component's blur of a sub-pixel plane, averaged back to pixels: the Gaussian of
  // covariance scale^2 (q.sigma^2 I + [[q.a, q.b], [q.b, -q.a]]), separable unless g.oriented.
  // Oriented: the planes' spectra (a 2D kernel is ~10x a separable blur, by DFT ~2x). The
  // convolution is circular; the pixels in use lie a blur's reach inside the box, so none wraps.
  const int dh = g.oriented ? cv::getOptimalDFTSize(sh) : 0;
  const int dw = g.oriented ? cv::getOptimalDFTSize(sw) : 0;
  const int planes = derivs ? kCoverPlanes : 1;
  if (g.oriented) {
    sc->spectra.resize(kCoverPlanes);
    for (int p = 0; p < planes; ++p) {
      cv::Mat in(sh, sw, CV_32F, cov + static_cast<size_t>(p) * sub);
      cv::copyMakeBorder(in, sc->tmp_a, 0, dh - sh, 0, dw - sw, cv::BORDER_REPLICATE);
      cv::dft(sc->tmp_a, sc->spectra[p]);
    }
  }
  Psf kernel_psf{-1.0, 0.0, 0.0, 0.0};  // the kernel whose spectrum sc->kernel_spectrum holds
  double kernel_scale = 0.0;
  // A component's blur of a sub-pixel plane, averaged back to pixels: the Gaussian of
  // covariance scale^2 (q.sigma^2 I + [[q.a, q.b], [q.b, -q.a]]), separable unless g.oriented.
  auto blur_down = [&](int plane_in, int component, int p, const Psf& q, double scale) {
    cv::Mat blurred;  // sw x sh
    if (!g.oriented) {
      cv::Mat in(sh, sw, CV_32F, cov + static_cast<size_t>(plane_in) * sub);
      const double sig = scale * q.sigma * g.s;
      const int ks = 2 * static_cast<int>(std::ceil(3.5 * sig)) + 1;
      cv::GaussianBlur(in, sc->tmp_a, cv::Size(ks, ks), sig, sig, cv::BORDER_REPLICATE);
      blurred = sc->tmp_a;
    } else {
      if (scale != kernel_scale || q.sigma != kernel_psf.sigma || q.a != kernel_psf.a ||
          q.b != kernel_psf.b) {
        OrientedSpectrum(q, scale * g.s, dh, dw, &sc->kernel, &sc->kernel_spectrum);
        kernel_psf = q, kernel_scale = scale;
      }
      cv::mulSpectrums(sc->spectra[plane_in], sc->kernel_spectrum, sc->product, 0);
      cv::dft(sc->product, sc->tmp_b, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
      blurred = sc->tmp_b(cv::Rect(0, 0, sw, sh));
    }
    cv::Mat out = cv::Mat(g.h, g.w, CV_32F, plane(component, p))(box);
    if (g.s == 1)
      blurred.copyTo(out);
    else
      cv::resize(blurred, out, out.size(), 0, 0, cv::INTER_AREA);  // in place: size, type match
  };
  // Over the box: out = (a - b) * scale (any of the three may alias).
  auto combine = [&](float* out, const float* a, const float* b, double scale) {
    for (int y = ry0; y < ry0 + rh; ++y)
      for (int x = rx0 + y * g.w, end = x + rw; x < end; ++x)
        out[x] = static_cast<float>((a[x] - b[x]) * scale);
  };
  const double ds = std::max(1e-3, 0.01 * sigma);  // sigma's forward difference
  Psf at_s = psf, at_a = psf, at_b = psf;
  at_s.sigma += ds;
  at_a.a += da;
  at_b.b += da;
  for (int p = 0; p < planes; ++p) blur_down(p, 0, p, psf, 1.0);
  if (derivs) blur_down(0, 0, 9, at_s, 1.0);  // G(sigma + ds), differenced below
  if (derivs && g.oriented) blur_down(0, 0, 11, at_a, 1.0), blur_down(0, 0, 12, at_b, 1.0);
  if (g.components > 1) {
    const double e = kappa - 1.0, dk = e > 0 ? kKappaStep : -kKappaStep;
    for (int p = 0; p < planes; ++p) blur_down(p, 1, p, psf, kappa);
    for (int p = 0; p < planes; ++p) combine(plane(1, p), plane(1, p), plane(0, p), 1.0 / e);
    if (derivs) {
      // D at a shifted parameter, less D, over the step: component 1's derivative plane p.
      auto d_plane = [&](int p, const Psf& q, int g0_plane, double step) {
        blur_down(0, 1, p, q, kappa);
        combine(plane(1, p), plane(1, p), plane(0, g0_plane), 1.0 / e);
        combine(plane(1, p), plane(1, p), plane(1, 0), 1.0 / step);
      };
      d_plane(9, at_s, 9, ds);
      blur_down(0, 1, 10, psf, kappa + dk);
      combine(plane(1, 10), plane(1, 10), plane(0, 0), 1.0 / (e + dk));  // D at kappa + dk
      combine(plane(1, 10), plane(1, 10), plane(1, 0), 1.0 / dk);
      if (g.oriented) d_plane(11, at_a, 11, da), d_plane(12, at_b, 12, da);
    }
  }
  if (derivs) combine(plane(0, 9), plane(0, 9), plane(0, 0), 1.0 / ds);
  if (derivs && g.oriented)
    for (int p : {11, 12}) combine(plane(0, p), plane(0, p), plane(0, 0), 1.0 / da);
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

}  // namespace mct::model_fit_internal
