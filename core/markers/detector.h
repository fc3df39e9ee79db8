// Square-marker detection: OpenCV aruco candidates and decoding, then sub-pixel corners.
// Default corner estimator: edge points along each outer side, a line fitted per side (in
// undistorted coordinates when the camera is known), corners = intersections of adjacent lines.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/base/result.h"
#include "core/geometry/camera.h"
#include "core/markers/detection.h"
#include "core/markers/edge_refine.h"
#include "core/markers/model_fit.h"

namespace cv::aruco {
struct DetectorParameters;
}

namespace mct {

enum class CornerRefinement {
  kEdgeLines,  // ours (default): unbiased line-fit corners
  kSubpix,     // OpenCV CORNER_REFINE_SUBPIX
  kContour,    // OpenCV CORNER_REFINE_CONTOUR
  kNone,       // OpenCV CORNER_REFINE_NONE
};
std::optional<CornerRefinement> CornerRefinementFromName(
    const std::string& name);  // edge-lines|subpix|contour|none

struct MarkerDetectorOptions {
  std::string dictionary = "DICT_4X4_50";
  CornerRefinement refinement = CornerRefinement::kEdgeLines;
  bool inverted = false;             // white-on-black prints (OpenCV detectInvertedMarker)
  double min_perimeter_rate = 0.03;  // OpenCV minMarkerPerimeterRate
  // Adaptive-threshold windows (px) OpenCV tries, min, min + step, ... <= max (its defaults);
  // each costs one thresholding + contour pass over the searched pixels. Step 4 (3, 7, .., 23, as
  // PyPI OpenCV 5.0 set up for small markers) finds +1 % / +19 % / +6 % markers on the recall
  // bench's 4 cm 0.9 m / 2 cm / 1.3 m sets, but costs ~2x the full frame and 1.4x the region
  // search, and on bench_detection's set finds 1 % fewer with corner RMS 0.072 -> 0.076 px
  // (docs/benchmarks.md): not the default.
  int threshold_window_min = 3;
  int threshold_window_max = 23;
  int threshold_window_step = 10;
  // OpenCV minMarkerDistanceRate: candidates whose corners lie closer than this x the smaller
  // perimeter (mean over corners) count as one, the smaller removed before decoding. 4.6's
  // 0.05 also removed neighbouring small markers (a 12 px marker: 2.4 px); 0.01 keeps them, and
  // the nested contours of one marker that it lets through are merged after decoding
  // (ResolveOverlaps, as 4.7+ groups candidates).
  double min_marker_distance_rate = 0.01;
  // OpenCV perspectiveRemovePixelPerCell: samples per module side when the bits are read.
  // 8 decodes more 8-15 px markers (close-packed 10-15 px grid: 119 vs 101 of 200; PyPI OpenCV
  // 5.0 set up for small markers: <= 121), but on the sim rig the markers < 18 px it adds carry
  // an outward size bias that lifts MarkerAccuracy.SmallMarkersAreNotShrunk's mean from +0.006 %
  // to +0.03 % (limit 0.02 %): kept at OpenCV's 4 until the corner estimator handles them.
  int pixels_per_module = 4;
  // Candidates OpenCV 4.6 fails to decode (its nearest-neighbour read of 4 px per module, no
  // cell margin) read again from their module centres (DecodeModules, within 4.6's own error
  // allowance), edge-line fitted and kept if they verify as a tracked marker does or within
  // OpenCV's decoding allowance, and no other id fits better (MarkerDetector::RescueRejected).
  // Recall bench (4X4_50): 275 / 26 / 177 / 555 -> 308 / 123 / 258 / 574 true markers, no new
  // false positive (PyPI OpenCV 5.0 set up for small markers: 291 / 29 / 214 / 574); 6X6_250 and
  // APRILTAG_36h11 at 1.3 m 106 / 96 -> 172 / 198 (5.0: 131 / 120). Off by default (all of them;
  // rescue_clear, on, keeps the ones whose levels are measured clear): the markers
  // it adds are the oblique and blurred ones the edge-line estimator biases outward (paper-r1.3:
  // +0.3 to +2 % in size), which lifts MarkerAccuracy.SmallMarkersAreNotShrunk's mean to +0.035 %
  // (limit 0.02 %) until the estimator handles them (issue 9 item 2). Needs kEdgeLines.
  bool rescue_rejected = false;
  // The same rescue, but a rescued marker is kept only where the edge-line fit measured its
  // levels clear (EdgeLineScratch::last_levels_clear: modules >= small_module_px, or the
  // symmetric threshold of clear samples under the marker's own blur estimate and its bit-lift
  // model), so not the views without a blur estimate that carry the rescue's outward bias. Under
  // blur 4.6's 0-margin 4-px cell read rejects most small markers (paper-r1.3, sigma 1.1 px: all
  // 20 that OpenCV 5.0's small set-up found and we did not), while their module centres read
  // cleanly. Recall bench, paper-r1.3 4 cm at blur 0.8 / 1.1 / 1.3 / 1.5 px: 177 / 42 / 6 / 0 ->
  // 213 / 142 / 76 / 23 (5.0 small set-up: 214 / 48 / 7 / 0), no false positive; caliscope 555
  // -> 571 (574), fp 1 (12); MarkerAccuracy.SmallMarkersAreNotShrunk -0.018 % (limit 0.02 %).
  // Off by default (docs/benchmarks.md, session 17): under tone curves the markers it adds are
  // biased (MarkerTone.CornersAreUnbiasedUnderGammaAndInverseGamma, gamma 2.2, sigma 1.5 px, 22
  // px at 45 deg with the tone correction: +0.40 px, limit 0.1; MarkerResponse's gamma 0.45,
  // sigma 1.2 cell 0.0302 px from the oracle, limit 0.03). `mctrack detect --rescue-clear`.
  // rescue_rejected (all) includes these. Needs kEdgeLines.
  bool rescue_clear = false;
  EdgeLineOptions edge_lines;  // used by kEdgeLines
  // Experimental, off (issue 9 item 2): after the edge lines, every decoded marker's corners from
  // a model of the whole marker (bits, border, quiet zone, a fitted Gaussian blur and levels)
  // fitted to its pixels (model_fit.h), in the response's linear light; a marker whose fit fails
  // keeps its edge-line corners. Offline cost (a few ms per marker). Needs kEdgeLines.
  bool model_fit = false;
  MarkerModelFitOptions model;
  bool Check(std::string* why) const;
};

class MarkerDetector {
 public:
  static Result<std::unique_ptr<MarkerDetector>> Create(const MarkerDetectorOptions& options);
  ~MarkerDetector();

  // gray: CV_8UC1. camera (borrowed for the call, may be null): lets the edge-line estimator fit
  // in undistorted coordinates so that curved edges of distorted lenses stay unbiased.
  // Returns detections sorted by id; thread-compatible (one detector per thread).
  std::vector<MarkerObservation> Detect(const cv::Mat& gray, const Camera* camera = nullptr) const;
  // The same into *out (cleared, capacity reused).
  void Detect(const cv::Mat& gray, const Camera* camera, std::vector<MarkerObservation>* out) const;
  // Searches only gray(region) (clipped to the image) and APPENDS its detections to *out,
  // unsorted, corners in full-image pixels. Aruco's perimeter limits stay the full image's (in
  // px) and the edge-line fit runs on the full image, so a marker lying at least ~12 px (the
  // largest adaptive-threshold half-window) inside the region's interior sides gets the same
  // id and corners as Detect(gray). OpenCV allocates internally.
  void DetectInRegion(const cv::Mat& gray, const cv::Rect& region, const Camera* camera,
                      std::vector<MarkerObservation>* out) const;
  // Tracking without a search: refines a predicted quad of marker `id` (raw px, OpenCV order)
  // with the edge-line fit and appends it to *out if the refined quad lies within the full
  // frame's perimeter limits and at most max_module_errors of its modules disagree with that
  // id's bits (CheckModules), at the edge-line contrast. False (nothing appended) otherwise, and
  // always unless the refinement is kEdgeLines. No allocation once *out has capacity.
  bool RefinePredicted(const cv::Mat& gray, const Camera* camera, int id,
                       const std::array<Eigen::Vector2d, 4>& predicted, int max_module_errors,
                       std::vector<MarkerObservation>* out) const;
  // Markers (since Create) whose edge-line fit failed and that kept OpenCV's unrefined corners.
  int edge_line_fallbacks() const;
  // Detections (since Create) removed because a better-fitting one overlapped them.
  int overlaps_merged() const;
  // Detections (since Create) dropped because their edge-line fit failed and OpenCV's quad did
  // not verify either (more than 1 module disagreeing with the decoded id).
  int unverified_dropped() const;
  // Detections (since Create) dropped because at their final corners another id or rotation of
  // the dictionary fits their modules better than the decoded one (IdentityHolds).
  int wrong_ids_dropped() const;
  // Detections (since Create) of quads OpenCV 4.6 failed to decode, read from their module
  // centres instead and verified at their edge-line corners (RescueRejected).
  int rejected_rescued() const;
  // Of those, the ones that verified only within OpenCV's own decoding allowance (more than 1
  // module off at the fitted corners; RescueVerifies).
  int rescued_within_allowance() const;
  // Detections (since Create) whose corners came from the whole-marker fit (model_fit), and
  // those whose fit declined (they kept their edge-line corners).
  int model_fits() const;
  int model_fits_declined() const;
  // The OpenCV 4.6 parameters detectMarkers runs with (the full frame's), and OpenCV's decoding
  // allowance as module counts (border errors, correctable inner ones): for diagnostics that
  // replay the pipeline (bench/bench_recall_stages.cc).
  const cv::aruco::DetectorParameters& aruco_parameters() const;
  int border_allowance() const;
  int inner_allowance() const;

 private:
  MarkerDetector();
  void AppendObservation(int j, const cv::Point& offset, std::vector<MarkerObservation>* out) const;
  void FinishObservations(const cv::Mat& gray, const Camera* camera, size_t first,
                          std::vector<MarkerObservation>* out) const;
  void KeepRejected(const cv::Point& offset) const;
  void RescueRejected(const cv::Mat& gray, const Camera* camera, size_t first,
                      std::vector<MarkerObservation>* out) const;
  bool RescueVerifies(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                      const MarkerBits& bits, int* within_allowance) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mct
