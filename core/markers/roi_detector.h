// Tracking-mode marker detection: each predicted marker's quad (raw px, from the last pose) is
// grown by a margin into a region of interest, overlapping regions are merged and only those are
// searched; the full frame is searched when there are no predictions, every n-th call and on the
// call after a loss: a predicted marker that was detected on the previous call is missing (it
// moved faster than the margin, or is occluded). Predicted markers never detected (too oblique,
// too small) do not count as lost, else every call would become a full frame.
// With refine_tracked, a precise prediction of a marker detected on the previous call is refined
// in place and verified by its modules (MarkerDetector::RefinePredicted), without aruco's
// threshold + contour search; only the predictions that fail or are not tracked get regions.
// With defer_full_frame the periodic and on-loss full frames are not run here: the call searches
// its regions and reports full_frame_due, and the caller runs the full frame off the latency
// path (the daemon's background discovery) and feeds what it finds back as predictions.
#pragma once

#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/base/result.h"
#include "core/geometry/camera.h"
#include "core/markers/detection.h"
#include "core/markers/detector.h"

namespace mct {

struct PredictedMarker {
  int id = -1;
  std::array<Eigen::Vector2d, 4> corners;  // raw (distorted) px, predicted, OpenCV order
  // Within ~2 px (a current pose's projection): may be refined in place (refine_tracked). False
  // for quads grown around an uncertain position, which only place a region.
  bool precise = true;
};

struct TrackingDetectorOptions {
  int full_frame_every_n = 10;   // full-frame search every n-th call (1 = always, 0 = never)
  double margin_fraction = 0.3;  // region margin per side, fraction of the quad's longer bbox side
  // ... and at least this (px): the adaptive threshold's half-window (11 px with OpenCV's
  // defaults) plus aruco's 3 px border distance plus prediction error, so that a marker
  // predicted within ~8 px gets exactly the full-frame corners.
  double min_margin_px = 24.0;
  bool full_frame_on_loss = true;
  // Calls already counted towards the first periodic full frame (0 .. n-1): cameras of one rig
  // get different phases so that their full frames do not all fall on the same frame set.
  int full_frame_phase = 0;
  // Periodic / on-loss full frames are left to the caller (summary.full_frame_due); only a call
  // without predictions still searches the full frame itself.
  bool defer_full_frame = false;
  // Tracked markers are refined from their prediction and verified, not searched (see above);
  // needs CornerRefinement::kEdgeLines. At most max_module_errors of the (n+2)^2 modules may
  // disagree with the marker's bits (1: a module blurred across the midpoint on a small marker).
  bool refine_tracked = true;
  int max_module_errors = 1;
  // A prediction not found on its last 2 calls (too oblique to decode, occluded) has its region
  // searched only on the calls where its miss count is a multiple of n (n = 3: misses 3, 6, 9,
  // ...; 1 = every call); on the others it is skipped (counted).
  // Such regions cost aruco's whole search and were ~40 % of a region call's time on the sim rig;
  // n = 3: -20 % instructions per call, 2 % fewer markers found (acquired 1-2 frames later).
  int missed_search_every_n = 3;
  bool Check(std::string* why) const;
};

struct TrackingDetectSummary {
  bool full_frame = false;
  // defer_full_frame: a full frame was due on this call (periodic, or a predicted marker lost
  // on it); the caller should search this image's full frame elsewhere. Counts as done.
  bool full_frame_due = false;
  int refined = 0;          // predictions refined in place and verified (refine_tracked)
  int skipped = 0;          // predictions missed on recent calls and not searched on this one
  int rois = 0;             // regions searched after merging (0 on full-frame calls)
  int roi_pixels = 0;       // total pixels of those regions
  int predicted = 0;        // predictions refined, skipped, or whose region meets the image
  int found_predicted = 0;  // ... whose id was detected in this call
  int lost = 0;             // ... not detected although detected on the previous call
};

// One per camera thread; not thread-safe. Member buffers are reused across calls, but OpenCV's
// aruco (thresholding, contours, candidates) allocates internally on every search.
class TrackingDetector {
 public:
  static Result<std::unique_ptr<TrackingDetector>> Create(const MarkerDetectorOptions& detector,
                                                          const TrackingDetectorOptions& options);
  ~TrackingDetector();

  // gray: CV_8UC1. camera borrowed for the call (may be null; lets the edge-line fit undistort).
  // predictions empty -> full frame. *out is cleared and filled, sorted by id (then first
  // corner); a marker found in two regions is reported once. summary may be null.
  void Detect(const cv::Mat& gray, const Camera* camera,
              std::span<const PredictedMarker> predictions, std::vector<MarkerObservation>* out,
              TrackingDetectSummary* summary);
  // The next Detect searches the full frame (e.g. the tracker lost an object).
  void RequestFullFrame();

  const MarkerDetector& detector() const { return *detector_; }
  // Regions (after clipping and merging) of the last region call, for tests and visualisation.
  const std::vector<cv::Rect>& last_regions() const { return regions_; }

  // Grown, clipped boxes of the predictions (empty boxes dropped), then merged until no two
  // overlap. Exposed for tests.
  static void ComputeRegions(std::span<const PredictedMarker> predictions, const cv::Size& image,
                             const TrackingDetectorOptions& options, std::vector<cv::Rect>* boxes,
                             std::vector<int>* predicted_ids);

 private:
  TrackingDetector() = default;
  // Refines the tracked predictions in place (appended to *out, ids to refined_ids_) and
  // collects the others in untracked_.
  void RefineTracked(const cv::Mat& gray, const Camera* camera,
                     std::span<const PredictedMarker> predictions,
                     std::vector<MarkerObservation>* out);
  void DetectRegions(const cv::Mat& gray, const Camera* camera,
                     std::vector<MarkerObservation>* out);

  std::unique_ptr<MarkerDetector> detector_;
  TrackingDetectorOptions options_;
  int calls_since_full_ = 0;
  bool force_full_ = false;  // predictions on the first call came from somewhere: trust them
  std::vector<cv::Rect> regions_;
  std::vector<int> predicted_ids_;
  std::vector<int> previous_ids_;  // sorted ids detected on the previous call
  std::vector<int> refined_ids_;   // sorted ids refined in place on this call
  int skipped_ = 0;                // predictions skipped on this call (missed_search_every_n)
  std::vector<PredictedMarker> untracked_;  // predictions left to the region search
  // (id, consecutive calls on which it was predicted and not found), sorted by id; next_misses_
  // is the buffer the next list is built in (no allocation once warm).
  std::vector<std::pair<int, int>> misses_, next_misses_;
  int Misses(int id) const;
  void UpdateMisses(std::span<const PredictedMarker> predictions,
                    const std::vector<MarkerObservation>& found);
};

}  // namespace mct
