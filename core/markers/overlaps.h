// One marker per place: OpenCV 4.6's aruco, with its close-candidate filter relaxed so that
// neighbouring small markers survive (MarkerDetectorOptions::min_marker_distance_rate), returns
// the same marker several times from nested contours (the outer and inner edges of the black
// border, different threshold windows), and now and then a second id decoded from a quad that
// covers a real marker. OpenCV 4.7+ groups such candidates before decoding; we resolve them after
// decoding, from what the decoded quads say about the pixels: of overlapping detections the one
// whose (n+2)^2 modules agree best with its own id's bits (CheckModules) is kept.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/markers/detection.h"
#include "core/markers/edge_refine.h"

namespace mct {

struct OverlapSummary {
  int merged = 0;  // detections removed because a better-fitting one overlaps them
};

// Per-detection working state of ResolveOverlaps; kept by the caller between calls so that the
// detection threads' steady state allocates nothing (tests/test_daemon_alloc.cc).
struct OverlapScratch {
  struct Scored {
    cv::Rect2d box;
    std::array<cv::Point2f, 4> quad;
    double area = 0.0;
    bool valid = false;
    double error_rate = 1.0;  // module errors / modules
    double contrast = 0.0;
  };
  // Reserved up front: the first overlapping pair can come at any frame of a run, and a
  // vector's first growth then would be an allocation in the steady state.
  OverlapScratch() {
    scored.reserve(kReserve), order.reserve(kReserve), kept.reserve(kReserve);
    keep.reserve(kReserve);
    intersection.reserve(16);  // two convex quads intersect in at most 8 vertices
  }
  static constexpr size_t kReserve = 64;  // detections per call before the first growth
  std::vector<Scored> scored;
  std::vector<size_t> order, kept;
  std::vector<char> keep;
  std::vector<cv::Point2f> intersection;
};

// Resolves (*obs)[first..] in place (order kept). bits: per dictionary id (canonical
// orientation). inverted: a marker may be printed white on black (either polarity is scored).
// Two quads overlap when their intersection covers >= 25 % of the smaller one. O(k^2) in the k
// detections, bounding boxes first; CheckModules samples 5 points per module of each candidate.
OverlapSummary ResolveOverlaps(const cv::Mat& gray, const std::vector<MarkerBits>& bits,
                               bool inverted, size_t first, std::vector<MarkerObservation>* obs,
                               OverlapScratch* scratch);

}  // namespace mct
