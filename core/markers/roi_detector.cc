// TrackingDetector: regions = predicted quad bounding boxes grown by
// max(min_margin_px, margin_fraction * longer side), clipped, merged while any two overlap; each
// searched by MarkerDetector::DetectInRegion (same refinement as the full frame, full-image px).
// Tracked markers (refine_tracked) skip the search: MarkerDetector::RefinePredicted.
#include "core/markers/roi_detector.h"

#include <algorithm>
#include <cmath>

namespace mct {

bool TrackingDetectorOptions::Check(std::string* why) const {
  if (full_frame_every_n < 0) {
    if (why) *why = "full_frame_every_n must be >= 0 (0 = never)";
    return false;
  }
  if (full_frame_phase < 0 || (full_frame_every_n > 0 && full_frame_phase >= full_frame_every_n)) {
    if (why) *why = "full_frame_phase must be in [0, full_frame_every_n)";
    return false;
  }
  if (!(margin_fraction >= 0.0 && margin_fraction <= 10.0)) {
    if (why) *why = "margin_fraction must be in [0, 10]";
    return false;
  }
  if (missed_search_every_n < 1) {
    if (why) *why = "missed_search_every_n must be >= 1";
    return false;
  }
  if (max_module_errors < 0) {
    if (why) *why = "max_module_errors must be >= 0";
    return false;
  }
  if (!(min_margin_px >= 0.0 && min_margin_px <= 10000.0)) {
    if (why) *why = "min_margin_px must be in [0, 10000]";
    return false;
  }
  return true;
}

Result<std::unique_ptr<TrackingDetector>> TrackingDetector::Create(
    const MarkerDetectorOptions& detector, const TrackingDetectorOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError("tracking detector: " + why);
  auto det = MarkerDetector::Create(detector);
  if (!det.ok()) return det.error();
  std::unique_ptr<TrackingDetector> t(new TrackingDetector());
  t->detector_ = std::move(det.value());
  t->options_ = options;
  t->calls_since_full_ = options.full_frame_phase;
  // Room for as many markers per frame as a camera can see, so that a frame with more markers
  // than any before does not allocate on the detection thread (docs/daemon.md).
  constexpr int kMarkers = 64;
  t->regions_.reserve(kMarkers);
  t->predicted_ids_.reserve(kMarkers);
  t->previous_ids_.reserve(kMarkers);
  t->refined_ids_.reserve(kMarkers);
  t->untracked_.reserve(kMarkers);
  t->misses_.reserve(kMarkers);
  t->next_misses_.reserve(kMarkers);
  return t;
}

TrackingDetector::~TrackingDetector() = default;

void TrackingDetector::RequestFullFrame() { force_full_ = true; }

void TrackingDetector::ComputeRegions(std::span<const PredictedMarker> predictions,
                                      const cv::Size& image, const TrackingDetectorOptions& options,
                                      std::vector<cv::Rect>* boxes,
                                      std::vector<int>* predicted_ids) {
  boxes->clear();
  predicted_ids->clear();
  const cv::Rect frame(0, 0, image.width, image.height);
  for (const PredictedMarker& p : predictions) {
    Eigen::Vector2d lo = p.corners[0], hi = p.corners[0];
    bool finite = true;
    for (const Eigen::Vector2d& c : p.corners) {
      finite = finite && c.allFinite();
      lo = lo.cwiseMin(c);
      hi = hi.cwiseMax(c);
    }
    if (!finite) continue;
    const Eigen::Vector2d size = hi - lo;
    const double m = std::max(options.min_margin_px, options.margin_fraction * size.maxCoeff());
    // Clamp before converting to int so that wild predictions cannot overflow.
    const auto clamp = [](double v, double limit) { return std::clamp(v, -1.0, limit + 1.0); };
    const int x0 = static_cast<int>(std::floor(clamp(lo.x() - m, image.width)));
    const int y0 = static_cast<int>(std::floor(clamp(lo.y() - m, image.height)));
    const int x1 = static_cast<int>(std::ceil(clamp(hi.x() + m, image.width)));
    const int y1 = static_cast<int>(std::ceil(clamp(hi.y() + m, image.height)));
    const cv::Rect box = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1) & frame;
    if (box.width <= 0 || box.height <= 0) continue;  // predicted outside the image
    boxes->push_back(box);
    predicted_ids->push_back(p.id);
  }
  // Merge overlapping boxes; a merged box may newly overlap another, so repeat until stable.
  for (bool merged = true; merged;) {
    merged = false;
    for (size_t i = 0; i < boxes->size() && !merged; ++i) {
      for (size_t j = i + 1; j < boxes->size(); ++j) {
        if (((*boxes)[i] & (*boxes)[j]).area() == 0) continue;
        (*boxes)[i] |= (*boxes)[j];
        boxes->erase(boxes->begin() + static_cast<std::ptrdiff_t>(j));
        merged = true;
        break;
      }
    }
  }
  // Deterministic order regardless of prediction order.
  std::sort(boxes->begin(), boxes->end(), [](const cv::Rect& a, const cv::Rect& b) {
    return a.y != b.y ? a.y < b.y : a.x < b.x;
  });
}

void TrackingDetector::RefineTracked(const cv::Mat& gray, const Camera* camera,
                                     std::span<const PredictedMarker> predictions,
                                     std::vector<MarkerObservation>* out) {
  refined_ids_.clear();
  untracked_.clear();
  for (const PredictedMarker& p : predictions) {
    // Only markers found on the previous call: a marker aruco has not accepted yet (entering the
    // view, too oblique) is left to aruco: a marker enters tracking only once aruco accepted it.
    const bool tracked =
        options_.refine_tracked && p.precise &&
        std::binary_search(previous_ids_.begin(), previous_ids_.end(), p.id) &&
        std::find(refined_ids_.begin(), refined_ids_.end(), p.id) == refined_ids_.end();
    if (tracked && detector_->RefinePredicted(gray, camera, p.id, p.corners,
                                              options_.max_module_errors, out)) {
      refined_ids_.push_back(p.id);
      continue;
    }
    const int missed = Misses(p.id), n = options_.missed_search_every_n;
    if (missed < 2 || missed % n == 0)
      untracked_.push_back(p);
    else
      ++skipped_;
  }
  std::sort(refined_ids_.begin(), refined_ids_.end());
}

int TrackingDetector::Misses(int id) const {
  const auto it = std::lower_bound(misses_.begin(), misses_.end(), std::make_pair(id, 0));
  return it != misses_.end() && it->first == id ? it->second : 0;
}

// Predicted ids not in `found` (sorted by id) get one more miss; found or unpredicted ones none.
void TrackingDetector::UpdateMisses(std::span<const PredictedMarker> predictions,
                                    const std::vector<MarkerObservation>& found) {
  next_misses_.clear();
  for (const PredictedMarker& p : predictions) {
    const auto it =
        std::lower_bound(found.begin(), found.end(), p.id,
                         [](const MarkerObservation& o, int value) { return o.id < value; });
    if (it != found.end() && it->id == p.id) continue;
    next_misses_.emplace_back(p.id, Misses(p.id) + 1);
  }
  std::sort(next_misses_.begin(), next_misses_.end());
  next_misses_.erase(std::unique(next_misses_.begin(), next_misses_.end(),
                                 [](const auto& a, const auto& b) { return a.first == b.first; }),
                     next_misses_.end());
  misses_.swap(next_misses_);
}

void TrackingDetector::DetectRegions(const cv::Mat& gray, const Camera* camera,
                                     std::vector<MarkerObservation>* out) {
  const size_t first = out->size();  // before: the markers refined in place
  for (const cv::Rect& r : regions_) detector_->DetectInRegion(gray, r, camera, out);
  // A region around an untracked prediction can hold a marker refined in place: keep that one.
  const auto refined = [&](const MarkerObservation& o) {
    return std::binary_search(refined_ids_.begin(), refined_ids_.end(), o.id);
  };
  out->erase(std::remove_if(out->begin() + static_cast<std::ptrdiff_t>(first), out->end(), refined),
             out->end());
  const auto less = [](const MarkerObservation& a, const MarkerObservation& b) {
    if (a.id != b.id) return a.id < b.id;
    const Eigen::Vector2d& pa = a.corners[0];
    const Eigen::Vector2d& pb = b.corners[0];
    return pa.y() != pb.y() ? pa.y() < pb.y() : pa.x() < pb.x();
  };
  std::sort(out->begin(), out->end(), less);
  // Regions do not overlap after merging, so a duplicate is unexpected; drop it anyway (same
  // id, every corner within 1 px) so that a marker is never reported twice.
  const auto same = [](const MarkerObservation& a, const MarkerObservation& b) {
    if (a.id != b.id) return false;
    for (int i = 0; i < 4; ++i)
      if ((a.corners[i] - b.corners[i]).squaredNorm() > 1.0) return false;
    return true;
  };
  out->erase(std::unique(out->begin(), out->end(), same), out->end());
}

void TrackingDetector::Detect(const cv::Mat& gray, const Camera* camera,
                              std::span<const PredictedMarker> predictions,
                              std::vector<MarkerObservation>* out, TrackingDetectSummary* summary) {
  CV_Assert(gray.type() == CV_8UC1);
  const int n = options_.full_frame_every_n;
  const bool periodic = n > 0 && calls_since_full_ + 1 >= n;
  const bool due = force_full_ || periodic;
  const bool full = predictions.empty() || (due && !options_.defer_full_frame);
  TrackingDetectSummary s;
  s.full_frame = full;
  out->clear();
  skipped_ = 0;
  if (full) {
    refined_ids_.clear();
    ComputeRegions(predictions, gray.size(), options_, &regions_, &predicted_ids_);
    detector_->Detect(gray, camera, out);
  } else {
    RefineTracked(gray, camera, predictions, out);
    ComputeRegions(untracked_, gray.size(), options_, &regions_, &predicted_ids_);
    DetectRegions(gray, camera, out);
    s.refined = static_cast<int>(refined_ids_.size());
    s.skipped = skipped_;
    s.rois = static_cast<int>(regions_.size());
    for (const cv::Rect& r : regions_) s.roi_pixels += r.area();
  }
  if (full || due) {  // deferred: the caller's full frame of this image counts as the search
    calls_since_full_ = 0;
    force_full_ = false;
    s.full_frame_due = !full;
  } else {
    ++calls_since_full_;
  }
  s.predicted = static_cast<int>(predicted_ids_.size()) + s.refined + s.skipped;
  s.found_predicted = s.refined;
  for (const int id : predicted_ids_) {
    const auto it =
        std::lower_bound(out->begin(), out->end(), id,
                         [](const MarkerObservation& o, int value) { return o.id < value; });
    const bool found = it != out->end() && it->id == id;
    s.found_predicted += found ? 1 : 0;
    if (!found && std::binary_search(previous_ids_.begin(), previous_ids_.end(), id)) ++s.lost;
  }
  // A loss in a region call (moved beyond the margin, occluded): search the whole frame next
  // time. A loss on a full-frame call means it left the view: no retry.
  // Deferred: this very image is the one to search, so the caller is asked now.
  if (!full && options_.full_frame_on_loss && s.lost > 0) {
    if (options_.defer_full_frame) {
      s.full_frame_due = true;
      calls_since_full_ = 0;
    } else {
      force_full_ = true;
    }
  }
  UpdateMisses(predictions, *out);
  previous_ids_.clear();
  for (const MarkerObservation& o : *out)
    if (previous_ids_.empty() || previous_ids_.back() != o.id) previous_ids_.push_back(o.id);
  if (full) regions_.clear();
  if (summary) *summary = s;
}

}  // namespace mct
