// Marker corners from a model of the whole marker fitted to its pixels: the decoded bitmap with
// its border and a white quiet zone, mapped by the homography of the four corners (pixels, OpenCV
// order; (0,0) of the unit square = corner 0), blurred by a Gaussian of fitted sigma (optionally
// elongated, and a second component for the PSF's shape) and integrated over each pixel, at a
// fitted black level and contrast (either polarity).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/geometry/camera.h"
#include "core/markers/edge_refine.h"

namespace mct {

struct MarkerModelFitOptions {
  // White quiet zone around the marker, modules: the model is white out to this, and the fit
  // uses pixels out to half of it (beyond, the print's surroundings are unknown).
  double quiet_zone_modules = 1.0;
  // The model is fitted on the pixel grid first, then again on supersample x supersample
  // sub-pixels per pixel where the blur found is below supersample_below_sigma_px (a Gaussian
  // sampled once per pixel is not one there).
  int supersample = 2;
  double supersample_below_sigma_px = 1.6;
  // Levenberg-Marquardt steps per stage. A fit still moving at the limit is declined: with 30,
  // steep (66 deg) 11 px views and tone-curved ones were (paper-r1.3 sweep: corner max 1.2-1.6
  // px, docs/benchmarks.md), with 60 they converge; most fits take 10-25.
  int max_iterations = 60;
  // A corner moved further than this from its start: failed. The start (edge-line corners) and
  // the fit then disagree, and on real prints such fits followed a quiet zone that is not
  // uniform (caliscope: 7 of 1761 markers, 1.6-2.9 px, modules of 4-11 px).
  double max_shift_px = 1.5;
  // Where the start's modules are narrower than small_module_px (EdgeLineOptions's own limit,
  // below which the edge lines' per-edge model is biased) the start is less sure and the fit may
  // move a corner up to small_module_max_shift_px: on 2.7 px modules the edge-line corners were
  // measured up to 1.7 px inside the marker (webcam chain, blur 0.3 px) where the fit from them
  // ends within 0.25 px of the truth.
  double small_module_px = 4.0;
  double small_module_max_shift_px = 3.0;
  double min_contrast = 20.0;  // grey levels (linear light) between black and white
  double min_sigma_px = 0.2;   // the blur is kept within [min, max]
  double max_sigma_px = 2.5;
  double start_sigma_px = 0.8;
  // The blur's shape too: a second Gaussian of a fitted width ratio to the first, with its own
  // weight (a linear level). A narrower one with a positive weight is a peaked PSF (in focus,
  // diffraction, aberrations), with a negative one a flat-topped PSF (defocus, the pixel's own
  // aperture); a wider one with a negative weight is sharpening (the ISP's unsharp mask).
  bool psf_shape = false;
  // An elongated PSF (motion along one direction, astigmatism): the Gaussians' covariance gets a
  // fitted traceless part, from the round fit's result on (2D kernels by DFT: ~2.5x the cost).
  bool psf_oriented = false;
  // The camera's response too, per marker: the recorded grey as the model's light through
  // 255 (light / 255)^(1 / gamma), gamma fitted (1: linear; the meaning of --response-gamma),
  // for images not linearised before (a lut given: on top of it).
  bool fit_response = false;
  bool skip_saturated = true;          // pixels recorded at 0 or 255 are left out of the fit
  double start_psf_width_ratio = 0.5;  // second Gaussian's sigma / the first's, fitted within
  double min_psf_width_ratio = 0.3, max_psf_width_ratio = 3.0;
  bool Check(std::string* why) const;
};

struct MarkerModelFitSummary {
  bool converged = false;
  int iterations = 0;
  int pixels = 0;
  double sigma_px = 0.0;
  double black = 0.0, contrast = 0.0;  // linear-light grey; contrast < 0 for inverted prints
  double rms = 0.0;                    // residual grey level RMS
  // psf_shape: the wider Gaussian's sigma / the narrower's, and its share of the contrast
  // (negative: the PSF has a negative lobe, sharpening; above 1: flat-topped).
  double psf_width_ratio = 0.0;
  double psf_wide_weight = 0.0;
  // The covariance's axes: sqrt(major / minor eigenvalue) (1: round) and the major axis's
  // direction in the image, degrees from +x towards +y.
  double psf_elongation = 1.0;
  double psf_major_axis_deg = 0.0;
  double response_gamma = 1.0;  // fit_response: the fitted exponent
};

// Reusable buffers (one per detector / thread).
struct MarkerModelFitScratch {
  std::vector<float> cover;      // 9 planes of the sub-pixel grid: coverage and its 8 derivatives
  std::vector<float> pixel;      // the same per pixel after blur and integration
  std::vector<float> image;      // linearised grey of the region
  std::vector<float> log_image;  // fit_response: log(grey / 255)
  std::vector<unsigned char> used;
  std::vector<double> ideal;         // sub-pixel centres in ideal (undistorted) pixels, x y
  std::vector<double> ideal_pixels;  // the same for the pixel grid
  std::vector<Eigen::Vector2d> nodes;
  cv::Mat tmp_a, tmp_b;
  std::vector<cv::Mat> spectra;  // psf_oriented: the coverage planes' and a kernel's spectra
  cv::Mat kernel, kernel_spectrum, product;
};

// Refines `corners` in place (raw pixels); false (corners unchanged) if the region leaves the
// image, the fit does not converge, moves a corner too far (max_shift_px, small_module_*) or
// finds too little contrast. camera (may be null): the homography holds in its undistorted pixels
// (K x the normalised point), where a marker's sides are straight. lut: 256 linearising values of
// the recorded grey (null: the pixels as recorded).
bool FitMarkerModel(const cv::Mat& gray, const Camera* camera, const MarkerBits& bits,
                    const float* lut, const MarkerModelFitOptions& options,
                    MarkerModelFitScratch* scratch, std::array<Eigen::Vector2d, 4>* corners,
                    MarkerModelFitSummary* summary = nullptr);

}  // namespace mct
