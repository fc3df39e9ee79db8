// Internals of the edge-line corner estimator (edge_refine.cc) shared with its blur model of
// small-module markers (edge_model.cc). Not a public API: names may change with the estimator.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/markers/edge_refine.h"

namespace mct::edge_internal {

// edge_refine.cc
// Bilinear intensity; false outside the image (the 2x2 stencil must fit). The 50% crossing of
// the interpolated profile has a pixel-phase error of a few 0.01 px that is zero-mean over phases
// (bicubic interpolation was measured not to reduce it for sigma ~0.8 px blur).
// BilinearAt: the caller keeps (x, y) in [0, cols - 1) x [0, rows - 1).
inline float BilinearAt(const cv::Mat& g, double x, double y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const unsigned char* r0 = g.ptr<unsigned char>(y0) + x0;
  const unsigned char* r1 = r0 + g.step[0];
  const float top = r0[0] + fx * (r0[1] - r0[0]);
  const float bottom = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bottom - top);
}
// The same through a linearising response table (256 entries, EdgeLineOptions::response_gamma or
// response_lut; null: linear): each pixel is linearised before it is interpolated, as blur mixes
// light, not recorded grey.
inline float BilinearAt(const cv::Mat& g, double x, double y, const float* lut) {
  if (!lut) return BilinearAt(g, x, y);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const unsigned char* r0 = g.ptr<unsigned char>(y0) + x0;
  const unsigned char* r1 = r0 + g.step[0];
  const float top = lut[r0[0]] + fx * (lut[r0[1]] - lut[r0[0]]);
  const float bottom = lut[r1[0]] + fx * (lut[r1[1]] - lut[r1[0]]);
  return top + fy * (bottom - top);
}
// The linearising table of o for the refinement (null if linear), cached in sc.
const float* ResponseTable(const EdgeLineOptions& o, EdgeLineScratch* sc);
inline bool Bilinear(const cv::Mat& g, double x, double y, float* v) {
  if (!(x >= 0.0 && y >= 0.0 && x < g.cols - 1.0 && y < g.rows - 1.0)) return false;
  *v = BilinearAt(g, x, y);
  return true;
}

// Sub-sample position (in steps) where the profile v rises through thr, nearest to the
// steepest rise among samples [lo, hi].
bool LocateHalfLevel(const float* v, int lo, int hi, float thr, double* pos);
// Whether the sample at fraction u along side `side` has border-coloured inner neighbours
// within +-guard (fraction) along the side.
bool CleanSample(const MarkerBits& bits, int side, double u, double guard);
float Median(std::vector<float>& v);  // reorders v

// edge_model.cc: the blur model (see there).
// 0 if fewer than min_samples clean samples of side_mask give a rise.
double EstimateSigma(EdgeLineScratch& sc, unsigned side_mask, int m, double step,
                     size_t min_samples = 8);
// sigma: EstimateSigma of the same samples and side_mask (false unless in (0.2, 3) px).
bool ModelOffsets(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                  unsigned side_mask, const EdgeLineOptions& o, double sigma, EdgeLineScratch* sc);
// The model's symmetric level over the clean samples of side_mask (and use[k] > 0 if given).
// sampled: the model as the bilinear sampler sees it (EdgeLineOptions::model_sampling).
double ModelSymmetricLevel(unsigned side_mask, const std::vector<double>* use, double W,
                           double sigma, bool sampled, EdgeLineScratch* sc);
// Offsets (as ModelOffsets, whose cells it reuses) for the normalised threshold tau.
void ModelOffsetsAt(double tau, const EdgeLineOptions& o, double sigma, EdgeLineScratch* sc);
// Per sample (after ModelOffsets): the model profile's inner minimum and outer maximum,
// normalised (sc->model_dark / model_bright), as ProfileLevels reads the measured profile.
void ModelProfileLevels(double sigma, int m, double s0, double step, EdgeLineScratch* sc);
int MarkClearSamples(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                     unsigned side_mask, double sigma, double W, EdgeLineScratch* sc);
int WidestSide(const std::array<Eigen::Vector2d, 4>& c);
// The print's black (polarity-flipped grey) at the centres of the marker's bit modules whose four
// edge neighbours are border-coloured too; false if it has none. tmp: reused buffer.
bool InteriorDark(const cv::Mat& gray, const MarkerBits& bits,
                  const std::array<Eigen::Vector2d, 4>& quad, int polarity, std::vector<float>* tmp,
                  float* dark);
// Homography of the unit square (x right, y down; (0,0) = corner 0) onto the quad, pixels.
Eigen::Matrix3d SquareToQuad(const std::array<Eigen::Vector2d, 4>& c);
unsigned WideSides(const std::array<Eigen::Vector2d, 4>& c);

// edge_model.cc
Eigen::Vector2d SidePoint(const Eigen::Matrix3d& H, int side, double u, double d);
bool WhiteModule(const MarkerBits& bits, int side, int r, int j);
int NearbyWhiteCells(const MarkerBits& bits, const Eigen::Matrix3d& H, const EdgeSample& e,
                     double u, double sigma, EdgeModelCell* cells, int rows = 2, int columns = 1,
                     int max_cells = kMaxEdgeModelCells);
// adj: {d0, k} of the two adjacent sides (signed distance d0 + k s, px, > 0 outside that side),
// d0 <= kNoAdjacent: that side's quiet zone is out of reach.
constexpr double kNoAdjacent = -1e8;
void AdjacentMargins(const std::array<Eigen::Vector2d, 4>& quad, const EdgeSample& e, double* adj);
double ModelProfile(const EdgeModelCell* cells, int n, double sigma, double s, double* slope,
                    const double* adj = nullptr);
double ModelCrossing(const EdgeModelCell* cells, int n, double sigma, double tau,
                     const double* adj = nullptr);

// edge_fit.cc: the print's levels and blur fitted to every profile value of every sample through
// the blur model (black + (white - black) f_k(s - shift[side] - turn[side] t; sigma), with the
// white margin's end, a quiet zone of `quiet` modules, and level `beyond` past it); false if
// < 8 samples fit or the contrast is < min_contrast. Also the crossing offsets of the mid level
// (sc->offsets, clamped to +-max_offset_px) through the same model.
struct ModelLevelFit {
  double black = 0.0, white = 255.0, sigma = 0.0;
  std::array<double, 4> shift{};     // px along each side's outward normal, at its middle
  std::array<double, 4> turn{};      // ... its change per px along the side
  int samples = 0;                   // samples that fit (after one round of rejection)
  double rms = 0.0;                  // median per-sample RMS residual, grey
  double quiet = 0.0, beyond = 0.0;  // the quiet zone (modules) and the level beyond (0..1)
};
bool FitModelLevels(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad, int m,
                    double s0, double step, double min_contrast, double max_offset_px,
                    EdgeLineScratch* sc, ModelLevelFit* fit);

// edge_mid.cc: the print's black and contrast (and with fit_sigma the blur) fitted to the points
// within +-band_px of every sample's edge through the blur model's cells of ModelOffsets (which
// must have run on the same samples), one shift per sample; false if < 8 samples fit, the
// contrast is < min_contrast or the blur leaves (0.3, 2.5) px.
struct MidLevelFit {
  double black = 0.0, white = 255.0, sigma = 0.0;
  int samples = 0;   // samples that fit (after one round of rejection)
  double rms = 0.0;  // median per-sample RMS residual, grey
};
bool FitMidLevel(double sigma, bool fit_sigma, int m, double s0, double step, double band_px,
                 double min_contrast, EdgeLineScratch* sc, MidLevelFit* fit);

// tone_bias.cc: the tone-curve bias from the black border's width (see there).
// Profiles across the border at the white bits of the first row (sc->width_*), with the blur
// model's width at normalised level tau (the threshold's), where the model moves the width by at
// most max_excess_px (its correction is linear light's); their count.
int SampleBorderWidths(const cv::Mat& gray, const MarkerBits& bits,
                       const std::array<Eigen::Vector2d, 4>& quad, int polarity, double sigma,
                       double tau, const EdgeLineOptions& o, EdgeLineScratch* sc,
                       const float* lut = nullptr, double max_excess_px = 0.1);
// Median inward bias (px) of the crossings of thr on the outer edges; false if < 3 samples.
bool BorderWidthBias(const MarkerBits& bits, float thr, double step, EdgeLineScratch* sc,
                     double* bias);

}  // namespace mct::edge_internal
