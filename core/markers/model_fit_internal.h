// Internals of the whole-marker model fit (model_fit.h) shared by model_fit.cc (the solver) and
// model_fit_render.cc (the model rendered with its derivatives, the undistortion grid); not API.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/camera.h"
#include "core/markers/model_fit.h"

namespace mct::model_fit_internal {  // named: the unity build shares anonymous namespaces

// 8 corner coordinates, sigma, (psf_shape) the width ratio kappa, (psf_oriented) a and b.
constexpr int kParams = 13;  // and (fit_response) the response's exponent
// Per PSF component: the blurred coverage, its 8 corner derivatives, sigma's, kappa's, a's, b's.
constexpr int kPlanes = 13;
constexpr int kCoverPlanes = 9;       // before blur: coverage and its 8 corner derivatives
constexpr double kCornerStep = 1e-3;  // px, for the homography's derivatives
constexpr double kKappaStep = 0.01;   // for kappa's derivative, away from 1
constexpr double kKappaGap = 0.005;   // |kappa - 1| kept above this (the basis divides by it)
constexpr int kMaxLevels = 3;         // black and up to two contrasts
constexpr double kMinGamma = 0.3, kMaxGamma = 3.5;  // fit_response's exponent kept within

// The PSF: Gaussian components of covariance sigma^2 I + [[a, b], [b, -a]] (px^2; a = b = 0
// unless Grid::oriented: an elongated blur, motion along one direction), the second (psf_shape)
// scaled by kappa^2.
struct Psf {
  double sigma = 0.8, kappa = 0.5, a = 0.0, b = 0.0;
  double Anisotropy() const { return std::hypot(a, b); }  // px^2: half the eigenvalues' spread
};

struct Grid {
  int x0 = 0, y0 = 0, w = 0, h = 0;  // pixels
  int s = 2;                         // sub-pixels per pixel side
  int n = 4;                         // bits per side
  // Each sub-pixel's centre in ideal (undistorted) pixels, x y interleaved: the model's
  // homography holds there, not across a distorted image.
  const std::vector<double>* ideal = nullptr;
  int ux0 = 0, uy0 = 0, ux1 = 0, uy1 = 0;  // bounding box of the pixels in use, [0, 1)
  // PSF components (MarkerModelFitOptions::psf_shape), each with its own linear level: the
  // Gaussian G(sigma) and, with two, D = (G(kappa sigma) - G(sigma)) / (kappa - 1), which has no
  // net mass (component 0's level stays the contrast) and tends to sigma dG/dsigma at kappa = 1,
  // so kappa moves smoothly between a narrower and a wider second Gaussian.
  int components = 1;
  double min_kappa = 0.3, max_kappa = 3.0;
  bool oriented = false;  // a and b fitted (2D kernels instead of separable blurs)
  bool response = false;  // the response's exponent fitted (MarkerModelFitOptions::fit_response)
  double min_sigma = 0.2, max_sigma = 2.5;
};

// kappa within its bounds and off 1 by kKappaGap.
inline double ClampKappa(const Grid& g, double kappa) {
  kappa = std::clamp(kappa, g.min_kappa, g.max_kappa);
  if (std::abs(kappa - 1.0) < kKappaGap) kappa = kappa < 1.0 ? 1.0 - kKappaGap : 1.0 + kKappaGap;
  return kappa;
}

// The PSF within its bounds: sigma in [min, max], kappa (ClampKappa), and both eigenvalues
// sigma^2 -+ |(a, b)| within [min_sigma^2, max_sigma^2].
Psf ClampPsf(const Grid& g, Psf p);

// a's and b's forward difference, px^2: within the smallest eigenvalue ClampPsf allows.
inline double AnisotropyStep(const Grid& g) {
  return std::min(0.01, 0.5 * g.min_sigma * g.min_sigma);
}

// The spectrum of an oriented component's 2D kernel (Render): scale x the PSF's size in
// sub-pixels, on an h x w plane; kernel is its scratch.
void OrientedSpectrum(const Psf& q, double scale, int h, int w, cv::Mat* kernel, cv::Mat* spec);

// Module coordinates (0..n+2 across the border) from pixels of the quad c (OpenCV order).
Eigen::Matrix3d ModuleFromPixel(const std::array<Eigen::Vector2d, 4>& c, int n);

// The model's blurred white fraction per pixel of g (plane 0 of each component in sc->pixel) at
// corners c (ideal px) and the PSF; with derivs also its derivatives (planes 1-12).
void Render(const Grid& g, const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& c,
            const Psf& psf, bool derivs, MarkerModelFitScratch* sc);

// Ideal (undistorted, K x normalised) pixels from raw ones and back; cam null: the identity.
bool IdealFromRaw(const Camera* cam, const Eigen::Vector2d& raw, Eigen::Vector2d* ideal);
bool RawFromIdeal(const Camera* cam, const Eigen::Vector2d& ideal, Eigen::Vector2d* raw);
// The undistortion on a node grid over g's region, bilinear between nodes (IdealAt), and every
// sub-pixel centre of g at its g.s in ideal pixels (IdealGrid).
bool IdealNodes(const Camera* cam, const Grid& g, std::vector<Eigen::Vector2d>* nodes, int* nx);
Eigen::Vector2d IdealAt(const std::vector<Eigen::Vector2d>& nodes, int nx, double x, double y);
void IdealGrid(const Grid& g, const std::vector<Eigen::Vector2d>& nodes, int nx,
               std::vector<double>* out);

}  // namespace mct::model_fit_internal
