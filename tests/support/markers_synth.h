// Synthetic marker images for unit tests: a cv::aruco marker bitmap with a white margin, warped by
// the exact homography onto a grey background at 8x supersampling, INTER_AREA down-sampled,
// Gaussian-blurred, given seeded noise and optionally a tone curve (gamma). Pixel centres are at
// integer coordinates.
#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/markers/detection.h"

namespace mct::test {

struct SynthOptions {
  int width = 96;
  int height = 96;
  int supersample = 8;
  double blur_sigma_px = 0.8;
  double noise_sigma = 2.0;  // grey levels
  int black = 25;
  int white = 225;
  int background = 120;
  double margin = 0.25;   // white quiet zone, fraction of the marker side
  bool inverted = false;  // white-on-black print (the margin stays dark)
  // Camera tone curve after blur and noise (linear light): y = 255 (x / 255)^(1 / gamma).
  double gamma = 1.0;
};

struct SynthMarker {
  int id = 0;
  std::array<Eigen::Vector2d, 4> corners;  // exact outer corners c0..c3 in output pixels
};

// Renders the markers of `dictionary_id` with the given exact corners into one image.
cv::Mat RenderSynthMarkers(int dictionary_id, const std::vector<SynthMarker>& markers,
                           const SynthOptions& options, uint64_t seed);

// Corners of a square of side `side_px` (at the centre of its plane) seen under a random tilt
// up to max_tilt_deg and in-plane rotation, centred at `centre`: a pinhole view of a 3-D square
// at distance so that its apparent size is ~side_px. view_angle_deg gets the tilt if non-null.
std::array<Eigen::Vector2d, 4> RandomMarkerQuad(std::mt19937_64& rng, const Eigen::Vector2d& centre,
                                                double side_px, double max_tilt_deg,
                                                double* view_angle_deg = nullptr);

// Mean inward bias and error statistics of detected vs true corners (see docs/corner-accuracy.md):
// inward bias = (detected - true) . unit(true centre - true corner); centre = diagonal crossing.
// RandomMarkerQuad redrawn until its view angle is within 3 deg of tilt_deg (it tilts by
// max * sqrt(u): asking for the tilt itself).
std::array<Eigen::Vector2d, 4> MarkerQuadAtTilt(std::mt19937_64& rng, const Eigen::Vector2d& centre,
                                                double side_px, double tilt_deg);

struct CornerErrorStats {
  int markers = 0;
  double mean_inward_px = 0.0;
  double rms_px = 0.0;
  double p95_px = 0.0;
};
void AccumulateCornerErrors(const std::array<Eigen::Vector2d, 4>& truth,
                            const std::array<Eigen::Vector2d, 4>& detected,
                            std::vector<double>* inward, std::vector<double>* errors);
CornerErrorStats SummariseCornerErrors(const std::vector<double>& inward,
                                       std::vector<double> errors);

}  // namespace mct::test
