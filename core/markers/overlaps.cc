// ResolveOverlaps: score every detection by its module agreement, then keep detections best
// first, skipping any that overlaps one already kept.
#include "core/markers/overlaps.h"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "core/markers/module_check.h"

namespace mct {
namespace {

using Scored = OverlapScratch::Scored;

// The quad, its box and area: all that the overlap test needs.
Scored Shape(const MarkerObservation& o) {
  Scored s;
  for (int k = 0; k < 4; ++k)
    s.quad[k] =
        cv::Point2f(static_cast<float>(o.corners[k].x()), static_cast<float>(o.corners[k].y()));
  const cv::Mat quad(4, 1, CV_32FC2, s.quad.data());  // a header on the array: no allocation
  s.box = cv::boundingRect(quad);
  s.area = std::abs(cv::contourArea(quad));
  return s;
}

// Module agreement with its own id (the costly part: 5 samples per module).
void Score(const cv::Mat& gray, const std::vector<MarkerBits>& bits, bool inverted,
           const MarkerObservation& o, Scored* s) {
  if (o.id < 0 || o.id >= static_cast<int>(bits.size())) return;
  const ModuleCheckSummary m = CheckModules(gray, o.corners, bits[o.id]);
  if (!m.valid || m.modules == 0) return;
  const ModuleCheckSummary best = inverted && m.Inverted().errors < m.errors ? m.Inverted() : m;
  s->valid = true;
  s->error_rate = static_cast<double>(best.errors) / best.modules;
  s->contrast = std::abs(best.contrast);
}

bool Better(const Scored& a, const Scored& b) {
  if (a.valid != b.valid) return a.valid;
  if (a.error_rate != b.error_rate) return a.error_rate < b.error_rate;
  // Equal fit: the outer contour, as OpenCV 4.6's filter kept (the larger of two close
  // candidates); the edge-line fit starts from it.
  if (a.area != b.area) return a.area > b.area;
  return a.contrast > b.contrast;
}

bool Overlap(const Scored& a, const Scored& b, std::vector<cv::Point2f>* inter) {
  if ((a.box & b.box).area() <= 0.0) return false;
  const cv::Mat qa(4, 1, CV_32FC2, const_cast<cv::Point2f*>(a.quad.data()));
  const cv::Mat qb(4, 1, CV_32FC2, const_cast<cv::Point2f*>(b.quad.data()));
  const float common = cv::intersectConvexConvex(qa, qb, *inter, true);
  return common >= 0.25 * std::min(a.area, b.area);
}

}  // namespace

OverlapSummary ResolveOverlaps(const cv::Mat& gray, const std::vector<MarkerBits>& bits,
                               bool inverted, size_t first, std::vector<MarkerObservation>* obs,
                               OverlapScratch* scratch) {
  OverlapSummary summary;
  if (obs->size() <= first + 1) return summary;
  const size_t n = obs->size() - first;
  // Reused buffers (resize within their capacity after the first frames: no allocation).
  std::vector<Scored>& s = scratch->scored;
  s.resize(n);
  for (size_t i = 0; i < n; ++i) s[i] = Shape((*obs)[first + i]);
  // Only detections whose box meets another's can lose (Overlap needs that first), so only
  // those are scored; the usual tracking-region call has none and ends here.
  std::vector<char>& keep = scratch->keep;
  keep.assign(n, 1);  // 1: uncontested, kept; 0: contested, decided below
  bool any = false;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if ((s[i].box & s[j].box).area() > 0.0) {
        keep[i] = keep[j] = 0;
        any = true;
      }
  if (!any) return summary;
  for (size_t i = 0; i < n; ++i)
    if (!keep[i]) Score(gray, bits, inverted, (*obs)[first + i], &s[i]);
  std::vector<size_t>& order = scratch->order;
  order.clear();
  for (size_t i = 0; i < n; ++i)
    if (!keep[i]) order.push_back(i);
  // std::sort with the index as the last key: stable_sort's order without its temporary buffer.
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (Better(s[a], s[b])) return true;
    if (Better(s[b], s[a])) return false;
    return a < b;
  });
  std::vector<size_t>& kept = scratch->kept;
  kept.clear();
  for (const size_t i : order) {
    bool free = true;
    for (const size_t k : kept)
      if (Overlap(s[i], s[k], &scratch->intersection)) {
        free = false;
        break;
      }
    if (!free) continue;
    keep[i] = 1;
    kept.push_back(i);
  }
  size_t w = first;
  for (size_t i = 0; i < n; ++i)
    if (keep[i]) (*obs)[w++] = (*obs)[first + i];
  summary.merged = static_cast<int>(obs->size() - w);
  obs->resize(w);
  return summary;
}

}  // namespace mct
