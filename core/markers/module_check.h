// Verification of a marker quad without a search: the (n+2) x (n+2) module grid (one border
// module each side) is mapped onto the quad by the homography of the unit grid (c0 = top-left of
// the printed bitmap, OpenCV corner order) and every module is compared with the expected colour.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/markers/edge_refine.h"

namespace mct {

struct ModuleCheckSummary {
  bool valid = false;      // the quad's modules could be sampled (inside the image, non-degenerate)
  int modules = 0;         // (n + 2)^2
  int errors = 0;          // modules whose colour disagrees with border + bits (black on white)
  double contrast = 0.0;   // mean of expected-white minus expected-black modules (grey levels)
  int border_modules = 0;  // the ring of (n + 2)^2 - n^2 modules around the bits ...
  int border_errors = 0;   // ... and how many of `errors` are there (OpenCV counts them apart)
  // The same check for a white-on-black print: the two classes swap, their midpoint stays, so
  // every module's verdict flips.
  ModuleCheckSummary Inverted() const {
    return {valid,     modules,        modules - errors,
            -contrast, border_modules, border_modules - border_errors};
  }
  int InnerErrors() const { return errors - border_errors; }
};

// gray: CV_8UC1. bits: the marker's expected bits (black-on-white print; Inverted() for the
// other polarity). Each module is the mean of 5 bilinear samples (its centre and +-0.2 module
// diagonally), classified against the midpoint of the two expected classes' means. No allocation.
ModuleCheckSummary CheckModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                                const MarkerBits& bits);

// Every id's expected bright modules in each of its 4 readings (quarter turns), as bit masks over
// the (n+2) x (n+2) grid, row-major. Built once per dictionary: IdentityHolds compares a quad with
// every id and rotation, which is then a few popcounts instead of a pass over the bits each.
struct DictionaryModules {
  static constexpr int kMaxTotal = 12;  // the largest dictionary, 7x7 + border, is 9 x 9
  using Mask = std::array<std::uint64_t, (kMaxTotal * kMaxTotal + 63) / 64>;
  int total = 0;                  // n + 2; 0 when the dictionary is empty or too large
  std::vector<MarkerBits> bits;   // per id, as given
  std::vector<Mask> bright;       // [id * 4 + rotation]
  std::vector<int> bright_count;  // bits set in each mask
  static DictionaryModules FromBits(const std::vector<MarkerBits>& dictionary);
  int size() const { return static_cast<int>(bright.size() / 4); }
};

// The decoded identity holds at these corners: no other marker of the dictionary (any id, any of
// the 4 rotations, either polarity if inverted prints are allowed; also `id` itself rotated)
// matches the quad's modules with strictly fewer disagreeing modules than `id` as decoded. A
// wrong id decoded from a blurred 2-module quad fails this (seen: 9 of 36 modules off, another id
// 5); a true marker with a few blurred modules still fits its own bits best. Each candidate is
// classified against the midpoint of its own two classes' means, as CheckModules does. False also
// when the modules cannot be sampled. No allocation.
bool IdentityHolds(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                   const DictionaryModules& dictionary, int id, bool inverted);

// The dictionary marker that fits a quad's modules best (any id, any quarter turn, either
// polarity if inverted prints are allowed), each candidate classified as IdentityHolds does.
// OpenCV 4.6 reads a candidate's bits from a nearest-neighbour warp at 4 px per module with no
// cell margin, so on a 10-15 px marker each cell's count mixes its neighbours' blur and a true
// marker fails to decode; the mean of 5 bilinear samples at the module centres reads it.
struct ModuleDecode {
  bool valid = false;  // sampled, and one reading fits strictly better than any other
  int id = -1;
  int rotation = 0;  // the quad's corners c[(i + rotation) % 4] are the marker's c0..c3
  int errors = 0;    // disagreeing modules of that reading (in its polarity)
};
ModuleDecode DecodeModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                           const DictionaryModules& dictionary, bool inverted);

}  // namespace mct
