// A camera's response (tone curve) estimated once per camera from its markers (issue 9 item 2:
// scale-true corners under any imaging chain). A tone curve belongs to the camera and is constant
// over a recording, so it is estimated from every marker of every frame of that camera pooled,
// not per marker (3-40 noisy samples each: EdgeLineOptions::correct_tone_bias). The observable is
// the black border's width (tone_bias.cc): a bar of one module between the white margin and a
// white bit, whose two edges move into the dark by the same b for any monotone curve, so that the
// border measured at the estimator's threshold is 2 b narrower than the module of the marker's
// own quad. The response is a power law, linear = 255 (recorded / 255)^gamma
// (EdgeLineOptions::response_gamma); gamma is the root of the pooled median b over the border
// samples of all markers, each marker refined with its pixels linearised by that gamma.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/markers/detection.h"
#include "core/markers/edge_refine.h"

namespace mct {

struct ResponseEstimateOptions {
  EdgeLineOptions edge_lines;  // the estimator's (its response_gamma / response_lut are searched)
  double min_gamma = 0.25;     // search interval of gamma
  double max_gamma = 4.0;
  double tolerance = 0.002;  // bisection stops at this width of ln gamma
  int min_samples = 30;      // border samples pooled over all markers, else no estimate
  int max_markers = 3000;    // markers kept (the first ones added)
  int patch_margin_px = 8;   // pixels kept around each marker's quad
  // Border samples only where the blur model moves the width by at most this (a white bit
  // between black ones is dimmer and its crossing deeper; the per-marker correction's 0.1).
  double max_model_excess_px = 0.1;
  // No estimate (ok false) when its standard error exceeds this fraction of it: an undetermined
  // curve (real webcam cam0 of caliscope-4cam: 3.2 +- 2.0) must not be applied.
  double max_relative_se = 0.1;
  // Linear (gamma 1, ok, `linear` set) unless the estimate departs from 1 by more than this
  // fraction and 3 standard errors: in linear light the border width itself reads 0.001-0.014 px
  // narrow (its blur model's limit), which put the estimates at 0.95-1.04 (sim rig, blur sigma
  // 0.5-1.5 px, 0.9 and 1.3 m; docs/benchmarks.md), and applying them moved linear-light corners
  // by up to 0.012 px and cost detections.
  double min_departure = 0.05;
  bool Check(std::string* why) const;
};

struct ResponseEstimateSummary {
  bool ok = false;
  std::string why;              // if !ok
  double gamma = 1.0;           // EdgeLineOptions::response_gamma
  double gamma_se = 0.0;        // its standard error (the median over markers, through the slope)
  int markers = 0;              // markers added
  int markers_used = 0;         // ... with border samples at the estimate
  int samples = 0;              // border samples pooled at the estimate
  double bias_linear_px = 0.0;  // pooled median b with the pixels as recorded (gamma 1)
  double estimate = 1.0;        // the root found (gamma is 1 instead when `linear`)
  bool linear = false;          // the estimate could not be told from 1 (min_departure)
};

// The recorded grey levels linearised, 8 bit: lut(r) = round(255 (r / 255)^gamma) (CV_8U, 1 x 256),
// for cv::LUT over a whole image before detection, so that OpenCV's candidate search sees linear
// light too (under gamma 2.2 at blur sigma 1 px it finds 30 % fewer markers in the recorded
// image; docs/benchmarks.md).
cv::Mat ResponseLut8(double gamma);

// Collects marker patches of one camera (Add per frame), then estimates its response.
class ResponseEstimator {
 public:
  // bits: per dictionary id (DictionaryBits).
  ResponseEstimator(const ResponseEstimateOptions& options, std::vector<MarkerBits> bits);
  // gray: CV_8UC1; observations: its detections (raw px corners). Markers whose patch leaves
  // the image or whose id has no bits are skipped.
  void Add(const cv::Mat& gray, const std::vector<MarkerObservation>& observations);
  int markers() const { return static_cast<int>(patches_.size()); }
  ResponseEstimateSummary Estimate() const;
  // Pooled median b (px, + = crossings inside the edges of a dark-bordered print, the sign of
  // inverted prints' turned so that + = under-linearised for both) and sample count at gamma.
  double PooledBias(double gamma, int* samples, int* markers_used) const;

 private:
  struct Patch {
    cv::Mat gray;
    int id = 0;
    std::array<Eigen::Vector2d, 4> corners;  // in the patch
  };
  bool Root(double b1, double* gamma, std::string* why) const;
  double StandardError(double gamma, int markers) const;
  ResponseEstimateOptions options_;
  std::vector<MarkerBits> bits_;
  std::vector<Patch> patches_;
  mutable std::vector<float> pooled_;
};

}  // namespace mct
