// Unbiased marker corners from the four outer edges of the black border. For each side, edge
// points are located to sub-pixel precision along the side normal, a straight line is fitted
// (in undistorted normalised coordinates when the camera is known) and corner i is the
// intersection of side (i-1) and side i; side i runs from corner i to corner i+1 (OpenCV order).
#pragma once

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/geometry/camera.h"

namespace mct {

enum class EdgeLocator {
  kHalfLevel,     // 50% crossing between local dark and bright levels (default: least biased)
  kGradientPeak,  // peak of the directional derivative, sub-sample log-parabola fit
};

// A camera response's linear value of recorded level v (0..255), 0..255 scale: the one curve
// EdgeLineOptions::response_gamma names, for the corner sampler's table and the images' LUT.
inline double LinearFromRecorded(int v, double gamma) { return 255.0 * std::pow(v / 255.0, gamma); }

struct EdgeLineOptions {
  EdgeLocator locator = EdgeLocator::kHalfLevel;
  double corner_margin_fraction = 0.15;  // samples skip this fraction of the side at each end
  double min_corner_margin_px = 2.0;     // ... and at least this many pixels
  double sample_spacing_px = 0.75;       // between edge samples along a side
  int max_samples_per_side = 32;
  double search_half_width_px = 2.5;  // edge search range along the normal, +-
  double profile_step_px = 0.25;      // profile sampling step along the normal
  double min_contrast = 20.0;         // grey levels between dark and bright sides
  double outlier_sigmas = 3.0;        // rejection: |residual| > this * robust sigma
  double min_outlier_px = 0.15;       // ... but never tighter than this
  // Re-sample along the refined sides. Open (issue 9): with 2, corners refined from a start
  // 2 px off (a tracked prediction) differ from the full frame's by up to 0.06-0.08 px on one
  // paper-rig marker for some draws of the start (3 passes: < 0.05 px, but +50 % cost per marker).
  int iterations = 2;
  bool use_marker_bits = true;  // prefer samples next to border-coloured modules
  // Half-level threshold from the profile's point symmetry at +-this distance from the edge
  // (clean samples); 0: the min / max levels of the profile halves (older, biased inwards).
  double symmetric_level_px = 1.25;
  // Remove the offset of edge points next to white modules (modelled per edge sample from the
  // marker's module geometry and blur), needs bits.
  bool correct_bit_lift = true;
  double max_bit_lift_px = 0.3;  // each sample's modelled offset is clamped to +-this
  // Both corrections above apply to markers whose modules (side / (bits + 2), of the current
  // quad) are narrower than this, px (needs bits): there the min / max levels are measured
  // biased (markers 0.15-0.3 % small at 12-15 px, 0.8 px blur). At 3.0-3.5 px modules the
  // corrections still remove a 0.1-0.15 px outward bias (sim paper rig, corners started from the
  // true quad), so the limit is 4 px.
  double small_module_px = 4.0;
  // Experimental, off (issue 9 item 2, docs/benchmarks.md "What carries the per-camera size
  // bias"): where the wide sides give no blur estimate, the blur from all sides' clean samples,
  // and without a symmetric threshold the crossing offsets of the plain mid level's model value
  // (the model's minima and maxima); measured: paper-r0.9 cam3 / cam4 +0.153 / +0.146 % ->
  // +0.139 / +0.134 %, paper-r1.3 cam3 -0.034 -> -0.063 %.
  bool model_levels = false;
  int model_levels_min_samples = 3;  // clean samples (all sides) for that blur estimate
  // Experimental, off: the blur model also includes the quiet zones beyond the two adjacent
  // sides (near the corners of a steep view's short sides), its symmetric level over the samples
  // the measured one used. With model_levels: paper-r0.9 cam4 +0.146 -> +0.106 %, but paper-r1.3
  // cam1 +0.065 -> +0.082 %.
  bool model_adjacent_margins = false;
  // Experimental, off: the model's symmetric levels as the bilinear profile sampler sees them.
  bool model_sampling = false;
  // Experimental, off (issue 9; docs/benchmarks.md "The rescued markers' bias"): small-module
  // markers with no clear sample for the symmetric threshold take it as the mid level between
  // the bright level and the print's black read at the centres of their solid black bit modules
  // (edge_model.cc, InteriorDark), where it has some. With MarkerDetectorOptions::rescue_rejected
  // MarkerAccuracy's small-marker size +0.035 -> -0.005 %; but the rescued 45-70 deg views stay
  // +0.18..+0.6 % large (paper-r1.3 / r0.9), so neither is on by default.
  bool dark_from_interior = false;
  // Experimental, off (issue 9; docs/benchmarks.md "The black level fitted through the blur
  // model"): small-module markers whose wide sides give no blur estimate (< 8 clean samples) get
  // the print's black, white and blur fitted to every profile value of every sample through the
  // blur model (edge_fit.cc), the threshold at their mid level and the model's crossing offsets
  // of that level. With the rescue: the fitted markers from +0.1..+1.2 % to within 0.05 % in
  // every view-angle bin but one (paper-r1.3 default-found 55-71 deg -0.106 %), markers > 1 %
  // large 69 / 50 -> 4 (paper-r1.3 / r0.9); but MarkerAccuracy's small-marker size -0.061 %
  // (limit 0.02 %), paper-r1.3 cam3 +0.024 -> -0.189 %, and at 1.1 px blur on 15 px, 60 deg
  // markers -0.9 % (the threshold right, the offsets too large), so it is off.
  bool fit_model_levels = false;
  // Experimental, off (issue 9; docs/benchmarks.md "The fitted mid level, fast (session 17,
  // h/mid)"): every small-module marker's threshold is the print's mid level fitted to its edge
  // band (+-symmetric_level_px) through the blur model (edge_mid.cc: black, contrast and a shift
  // per sample by Gauss-Newton, the model's cells fixed), and its offsets the model's crossings of
  // that level (0.5), so that the level never follows the model's own symmetric level. Markers
  // without a blur estimate from the wide sides take one from all sides (or 1 px) to start from.
  // Measured with the rescue: MarkerAccuracy's small-marker size +0.035 -> +0.016 % and markers
  // > 1 % large 76 -> 6 (paper-r1.3 dump); but without the rescue -0.008 -> +0.038 %, the 45-71
  // deg views 0.2-0.6 % small where a quarter-side quiet zone ends inside the band, and +1.2-1.4
  // ms CPU per tracked 640x480 frame (~0.45 ms per marker), so it is off.
  bool fit_mid_level = false;
  // ... with the blur fitted too (the 25-75 % rise of the short wide sides' narrow modules reads
  // steep; docs/benchmarks.md "What shrinks the steep markers"); always for markers without one.
  bool fit_mid_level_sigma = false;
  // Remove the tone curve's bias (issue 9: gamma 2.2 put the corners 0.3-0.5 px inside): the
  // black border measured between the white margin and the white bits behind it is 2 b narrower
  // than the quad's module for a crossing b inside the edge, whatever the curve
  // (edge_width.cc); every edge point is moved out by the marker's median b. Needs bits.
  // Off by default (open): in linear light it moves markers under 18 px ~0.006 px inwards
  // (MarkerAccuracy.SmallMarkersAreNotShrunk: -0.064 % size, limit 0.02 %) and it moves the
  // real photo's corners up to 1.04 px from OpenCV's (RealPhotoMatchesOpenCvTutorial: 1.0).
  bool correct_tone_bias = false;
  // The camera's response (issue 9 item 2: a tone curve is the camera's, constant over a
  // recording): every pixel the estimator interpolates is first linearised,
  // linear = 255 (recorded / 255)^response_gamma, so that the blur model and the 50 % crossing
  // hold as in linear light. 1: linear (the pixels as recorded). Estimated per camera from the
  // markers' border widths by ResponseEstimator (core/markers/response.h), which uses this;
  // `mctrack detect` linearises the whole image instead (ResponseLut8), for OpenCV's search too.
  double response_gamma = 1.0;
  // Instead of response_gamma when not empty: 256 linearised values (0..255 scale, increasing) of
  // the recorded grey levels 0..255 (a known curve, e.g. a shoulder).
  std::vector<float> response_lut;
  bool Check(std::string* why) const;
};

// Bits of the decoded marker in canonical orientation (c0 = top-left of the printed bitmap),
// n x n row-major, 0 = same colour as the border. Lets the estimator prefer edge samples whose
// inner neighbour module is border-coloured, where the neighbouring bit edge cannot bias them.
struct MarkerBits {
  int n = 0;
  std::vector<unsigned char> bits;
  bool BorderColoured(int row, int col) const { return bits[row * n + col] == 0; }
};

// One edge sample: profile base point and outward normal (pixels), levels, marker-bits flag.
struct EdgeSample {
  int side = 0;
  Eigen::Vector2d base, normal;
  float dark = 0.0f, bright = 0.0f;
  bool clean = false;  // inner neighbour modules are border-coloured
};

// A white bit module within the blur reach of an edge sample (edge_model.cc's blur model): depth
// interval [a, b] along the sample's profile (s < 0) and its along-side blur weight.
struct EdgeModelCell {
  double a = 0.0, b = 0.0, along = 0.0;
};
constexpr int kMaxEdgeModelCells = 6;  // two bit rows x the sample's column and its neighbours

// Reusable buffers (one per detector / thread) so that refinement does not allocate per call.
struct EdgeLineScratch {
  // Room for the most samples `o` allows (4 sides x max_samples_per_side, profiles of the search
  // width), so that a marker larger than any before (the object coming closer late in a run)
  // does not grow the buffers while tracking. The tone correction's width profiles
  // (correct_tone_bias, off by default) are not covered.
  void Reserve(const EdgeLineOptions& o);

  std::vector<EdgeSample> samples;  // all four sides
  std::vector<float> profiles;      // samples.size() x profile length
  std::vector<float> levels;
  std::vector<Eigen::Vector2d> points;  // edge points of all sides (pixels or normalised)
  std::vector<double> weights;
  std::vector<double> residuals;
  std::vector<double> offsets;                  // per sample: blur-model crossing offset, px
  std::vector<double> threshold_use;            // per sample: 1 if a reference of the threshold
  std::vector<int> point_side;                  // side of points[k] (all four sides)
  std::vector<EdgeModelCell> model_cells;       // per sample: kMaxEdgeModelCells slots
  std::vector<int> model_cell_counts;           // per sample: slots used
  std::vector<double> model_adjacent;           // per sample: 4 (ModelProfile's adj)
  std::vector<float> model_dark, model_bright;  // per sample: model profile's levels (0..1)
  std::vector<Eigen::Vector2d> side_points;
  std::vector<double> side_weights;
  std::vector<float> width_profiles;  // profiles across the border at white bits
  struct WidthSampleRef {
    size_t offset;  // into width_profiles
    int m;          // samples
    double s0, w;   // first sample's s (px from the outer edge) and the quad's module depth px
    double excess;  // blur model's width of the border at 50 % minus w, px (linear light)
  };
  std::vector<WidthSampleRef> width_samples;
  std::vector<float> response_table;  // ResponseTable's cache (256) ...
  double response_table_gamma = 1.0;  // ... of this response_gamma
  double model_tau = 0.5;             // ModelOffsets' normalised threshold of the last marker
  double tone_bias_px = 0.0;          // of the last refined marker (diagnostics)
  // The last refined marker's last pass, for ResponseEstimator (response.h): its polarity,
  // blur estimate (0: none), the blur model's normalised threshold and each side's threshold.
  int last_polarity = 0;
  double last_sigma = 0.0, last_tau = 0.5;
  // Whether the last marker's threshold level was measured where its bias is modelled: modules
  // of small_module_px or wider (plain levels), or the symmetric level of clear samples under a
  // blur estimate. False: small modules without one (the outward-biased views of the rescue,
  // docs/benchmarks.md "The rescued markers' bias").
  bool last_levels_clear = false;
  std::array<float, 4> last_threshold{};
  // Whether the last marker's levels were fitted (EdgeLineOptions::fit_model_levels), and them.
  bool last_fitted = false;
  double last_black = 0.0, last_white = 0.0;
  // FitMidLevel's per-sample state (edge_mid.cc): shift px, in use, RMS, Schur terms (6 each),
  // module depth.
  std::vector<double> mid_shift, mid_use, mid_rms, mid_terms, mid_hdd;
  bool last_mid = false;  // the last marker's threshold was the fitted mid level
  // The quad the last pass sampled around (its model's geometry; diagnostics).
  std::array<Eigen::Vector2d, 4> last_quad{};
};

// Refines `corners` (pixels, OpenCV order) in place. gray: CV_8UC1. camera and bits may be
// null. Returns false (corners unchanged) when a side has too few edge points or the fit is
// degenerate; the caller then keeps its own corners.
bool RefineCornersEdgeLines(const cv::Mat& gray, const Camera* camera, const MarkerBits* bits,
                            const EdgeLineOptions& options, EdgeLineScratch* scratch,
                            std::array<Eigen::Vector2d, 4>* corners);

}  // namespace mct
