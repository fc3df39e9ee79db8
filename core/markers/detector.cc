// MarkerDetector: OpenCV 4.6 aruco candidates + decoding (the only file calling detectMarkers,
// whose API changes in 4.7), one detection per place (ResolveOverlaps), then the chosen corner
// refinement; a quad whose edges cannot be fitted is kept only if its modules verify. Corners
// c0..c3 in OpenCV order.
#include "core/markers/detector.h"

#include <algorithm>
#include <numeric>

#include <opencv2/aruco.hpp>

#include "core/markers/dictionary.h"
#include "core/markers/edge_model.h"
#include "core/markers/edge_refine.h"
#include "core/markers/module_check.h"
#include "core/markers/overlaps.h"

namespace mct {

std::optional<CornerRefinement> CornerRefinementFromName(const std::string& name) {
  if (name == "edge-lines") return CornerRefinement::kEdgeLines;
  if (name == "subpix") return CornerRefinement::kSubpix;
  if (name == "contour") return CornerRefinement::kContour;
  if (name == "none") return CornerRefinement::kNone;
  return std::nullopt;
}

namespace {

// The full frame's marker perimeter limits in px, as aruco computes them from its rates:
// (unsigned)(rate * the image's larger side).
struct PerimeterLimitsPx {
  unsigned min_px, max_px;
};
PerimeterLimitsPx FullFramePerimeterPx(const cv::aruco::DetectorParameters& p, const cv::Mat& g) {
  const double side = std::max(g.cols, g.rows);
  return {static_cast<unsigned>(p.minMarkerPerimeterRate * side),
          static_cast<unsigned>(p.maxMarkerPerimeterRate * side)};
}

// At most one of the (n+2)^2 modules of the quad disagrees with the bits (either polarity if
// inverted prints are allowed): the tolerance of RefinePredicted's default.
bool ModulesVerify(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                   const MarkerBits& bits, bool inverted) {
  const ModuleCheckSummary m = CheckModules(gray, corners, bits);
  if (!m.valid) return false;
  return m.errors <= 1 || (inverted && m.Inverted().errors <= 1);
}

double QuadArea(const std::array<Eigen::Vector2d, 4>& q) {
  double a = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& p = q[i];
    const Eigen::Vector2d& r = q[(i + 1) % 4];
    a += p.x() * r.y() - r.x() * p.y();
  }
  return 0.5 * std::abs(a);
}

Eigen::Vector2d Centre(const std::array<Eigen::Vector2d, 4>& q) {
  return 0.25 * (q[0] + q[1] + q[2] + q[3]);
}

// p inside the convex quad q (either winding).
bool Inside(const std::array<Eigen::Vector2d, 4>& q, const Eigen::Vector2d& p) {
  int sign = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e = q[(i + 1) % 4] - q[i], d = p - q[i];
    const double cross = e.x() * d.y() - e.y() * d.x();
    const int s = cross > 0.0 ? 1 : (cross < 0.0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

// Two quads cover the same place: either's centre lies inside the other.
bool SamePlace(const std::array<Eigen::Vector2d, 4>& a, const std::array<Eigen::Vector2d, 4>& b) {
  return Inside(a, Centre(b)) || Inside(b, Centre(a));
}

// A tracked marker's verification: at most max_errors of the modules disagree with the bits, in
// a polarity whose bright modules are at least min_contrast above its dark ones (a low-contrast
// patch fits any bits under the midpoint of its two classes).
bool ModulesVerifyWithContrast(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                               const MarkerBits& bits, bool inverted, int max_errors,
                               double min_contrast) {
  const ModuleCheckSummary check = CheckModules(gray, corners, bits);
  const ModuleCheckSummary inv = inverted ? check.Inverted() : ModuleCheckSummary{};
  const auto accept = [&](const ModuleCheckSummary& m) {
    return m.valid && m.errors <= max_errors && m.contrast >= min_contrast;
  };
  return accept(check) || accept(inv);
}

}  // namespace

bool MarkerDetectorOptions::Check(std::string* why) const {
  if (!DictionaryIdFromName(dictionary)) {
    if (why) *why = "unknown marker dictionary '" + dictionary + "'";
    return false;
  }
  if (!(min_perimeter_rate > 0.0 && min_perimeter_rate < 4.0)) {
    if (why) *why = "min_perimeter_rate must be in (0, 4)";
    return false;
  }
  if (threshold_window_min < 3 || threshold_window_max < threshold_window_min ||
      threshold_window_step < 1) {
    if (why) *why = "threshold windows: need 3 <= min <= max and step >= 1";
    return false;
  }
  if (!(min_marker_distance_rate >= 0.0 && min_marker_distance_rate < 1.0)) {
    if (why) *why = "min_marker_distance_rate must be in [0, 1)";
    return false;
  }
  if (pixels_per_module < 1 || pixels_per_module > 32) {
    if (why) *why = "pixels_per_module must be in [1, 32]";
    return false;
  }
  std::string edge_why;
  if (!edge_lines.Check(&edge_why)) {
    if (why) *why = "edge_lines: " + edge_why;
    return false;
  }
  if (model_fit && !model.Check(&edge_why)) {
    if (why) *why = "model: " + edge_why;
    return false;
  }
  return true;
}

struct MarkerDetector::Impl {
  MarkerDetectorOptions options;
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::DetectorParameters> params;
  EdgeLineOptions edge_options;
  std::vector<MarkerBits> bits;  // per dictionary id, canonical orientation
  DictionaryModules modules;     // the same as masks, for IdentityHolds
  // Per-call buffers, kept to avoid reallocating (Detect is thread-compatible, not thread-safe).
  mutable std::vector<std::vector<cv::Point2f>> cv_corners;
  mutable std::vector<int> cv_ids;
  mutable std::vector<std::vector<cv::Point2f>> cv_rejected;     // candidates 4.6 did not decode
  mutable std::vector<std::array<Eigen::Vector2d, 4>> rejected;  // the same in full-image px
  // OpenCV's own decoding allowance, as module counts: border errors up to
  // maxErroneousBitsInBorderRate x n^2, inner ones up to maxCorrectionBits x errorCorrectionRate;
  // the rescue's decoding takes their sum.
  int border_allowance = 0, inner_allowance = 0;
  int rescue_max_errors = 0;
  mutable std::vector<int> order;
  mutable EdgeLineScratch scratch;
  mutable MarkerModelFitScratch model_scratch;
  mutable int model_fits = 0, model_fit_failures = 0;
  mutable int edge_fallbacks = 0;
  mutable int overlaps_merged = 0;
  mutable OverlapScratch overlap_scratch;  // ResolveOverlaps' buffers, reused per call
  mutable int unverified = 0;
  mutable int wrong_ids = 0;
  mutable int rescued = 0;
  mutable int rescued_last = 0;              // by the last FinishObservations
  mutable int rescued_within_allowance = 0;  // rescued with > 1 module off (RescueVerifies)
};

MarkerDetector::MarkerDetector() : impl_(std::make_unique<Impl>()) {}
MarkerDetector::~MarkerDetector() = default;

Result<std::unique_ptr<MarkerDetector>> MarkerDetector::Create(
    const MarkerDetectorOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError("marker detector: " + why);
  std::unique_ptr<MarkerDetector> det(new MarkerDetector());
  Impl& im = *det->impl_;
  im.options = options;
  im.edge_options = options.edge_lines;
  im.scratch.Reserve(im.edge_options);
  im.dictionary = GetDictionary(*DictionaryIdFromName(options.dictionary));
  im.params = cv::aruco::DetectorParameters::create();
  im.params->minMarkerPerimeterRate = options.min_perimeter_rate;
  im.params->detectInvertedMarker = options.inverted;
  im.params->adaptiveThreshWinSizeMin = options.threshold_window_min;
  im.params->adaptiveThreshWinSizeMax = options.threshold_window_max;
  im.params->adaptiveThreshWinSizeStep = options.threshold_window_step;
  im.params->minMarkerDistanceRate = options.min_marker_distance_rate;
  im.params->perspectiveRemovePixelPerCell = options.pixels_per_module;
  switch (options.refinement) {
    case CornerRefinement::kSubpix:
      im.params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
      break;
    case CornerRefinement::kContour:
      im.params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR;
      break;
    case CornerRefinement::kNone:
    case CornerRefinement::kEdgeLines:  // ours runs on OpenCV's unrefined corners
      im.params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
      break;
  }
  im.bits = DictionaryBits(*DictionaryIdFromName(options.dictionary));
  im.modules = DictionaryModules::FromBits(im.bits);
  // What 4.6 tolerates when it decodes a candidate, as a count of the (n+2)^2 modules: border
  // errors up to maxErroneousBitsInBorderRate x n^2, inner ones up to maxCorrectionBits x
  // errorCorrectionRate (4X4_50: 5 + 0).
  const int n = im.dictionary->markerSize;
  im.border_allowance = static_cast<int>(n * n * im.params->maxErroneousBitsInBorderRate);
  im.inner_allowance =
      static_cast<int>(im.dictionary->maxCorrectionBits * im.params->errorCorrectionRate);
  im.rescue_max_errors = im.border_allowance + im.inner_allowance;
  // Detect's per-call index: grown only by a frame with more decoded candidates than any before,
  // which under load happened after the warm-up (4 allocations on a detection thread in
  // DaemonAlloc); 1024 candidates (4 kB) is more than any image here decodes.
  im.order.reserve(1024);
  return det;
}

std::vector<MarkerObservation> MarkerDetector::Detect(const cv::Mat& gray,
                                                      const Camera* camera) const {
  std::vector<MarkerObservation> out;
  Detect(gray, camera, &out);
  return out;
}

void MarkerDetector::Detect(const cv::Mat& gray, const Camera* camera,
                            std::vector<MarkerObservation>* out) const {
  CV_Assert(gray.type() == CV_8UC1);
  Impl& im = *impl_;
  im.cv_corners.clear();
  im.cv_ids.clear();
  im.cv_rejected.clear();
  if (im.options.rescue_rejected || im.options.rescue_clear)
    cv::aruco::detectMarkers(gray, im.dictionary, im.cv_corners, im.cv_ids, im.params,
                             im.cv_rejected);
  else
    cv::aruco::detectMarkers(gray, im.dictionary, im.cv_corners, im.cv_ids, im.params);
  KeepRejected(cv::Point(0, 0));
  im.order.resize(im.cv_ids.size());
  std::iota(im.order.begin(), im.order.end(), 0);
  // Stable by id, then by first corner so duplicates of an id come out deterministically.
  std::sort(im.order.begin(), im.order.end(), [&](int a, int b) {
    if (im.cv_ids[a] != im.cv_ids[b]) return im.cv_ids[a] < im.cv_ids[b];
    const cv::Point2f& pa = im.cv_corners[a][0];
    const cv::Point2f& pb = im.cv_corners[b][0];
    return pa.y != pb.y ? pa.y < pb.y : pa.x < pb.x;
  });
  out->clear();
  for (const int j : im.order) AppendObservation(j, cv::Point(0, 0), out);
  FinishObservations(gray, camera, 0, out);
  // Rescued detections come last: each moves to the end of its id's run (ids stay sorted).
  const size_t kept = out->size() - std::min(out->size(), static_cast<size_t>(im.rescued_last));
  for (size_t k = kept; k < out->size(); ++k) {
    const auto at =
        std::upper_bound(out->begin(), out->begin() + static_cast<long>(k), (*out)[k].id,
                         [](int id, const MarkerObservation& o) { return id < o.id; });
    std::rotate(at, out->begin() + static_cast<long>(k), out->begin() + static_cast<long>(k) + 1);
  }
}

void MarkerDetector::DetectInRegion(const cv::Mat& gray, const cv::Rect& region,
                                    const Camera* camera,
                                    std::vector<MarkerObservation>* out) const {
  CV_Assert(gray.type() == CV_8UC1);
  const cv::Rect r = region & cv::Rect(0, 0, gray.cols, gray.rows);
  if (r.width <= 0 || r.height <= 0) return;
  Impl& im = *impl_;
  // OpenCV converts the perimeter rates to px with the searched image's larger side,
  // (unsigned)(rate * max(cols, rows)); rescale so the crop keeps the full frame's px limits
  // (+0.5 px so that the truncation lands on the same integer).
  const double roi_side = std::max(r.width, r.height);
  const auto [min_px, max_px] = FullFramePerimeterPx(*im.params, gray);
  struct RestoreRates {  // also if OpenCV throws
    cv::aruco::DetectorParameters& p;
    const double min_rate = p.minMarkerPerimeterRate, max_rate = p.maxMarkerPerimeterRate;
    ~RestoreRates() {
      p.minMarkerPerimeterRate = min_rate;
      p.maxMarkerPerimeterRate = max_rate;
    }
  } restore{*im.params};
  im.params->minMarkerPerimeterRate = (min_px + 0.5) / roi_side;
  im.params->maxMarkerPerimeterRate = (max_px + 0.5) / roi_side;
  im.cv_corners.clear();
  im.cv_ids.clear();
  im.cv_rejected.clear();
  if (im.options.rescue_rejected || im.options.rescue_clear)
    cv::aruco::detectMarkers(gray(r), im.dictionary, im.cv_corners, im.cv_ids, im.params,
                             im.cv_rejected);
  else
    cv::aruco::detectMarkers(gray(r), im.dictionary, im.cv_corners, im.cv_ids, im.params);
  KeepRejected(r.tl());
  const size_t first = out->size();
  for (size_t j = 0; j < im.cv_ids.size(); ++j) AppendObservation(static_cast<int>(j), r.tl(), out);
  FinishObservations(gray, camera, first, out);
}

// Appends aruco result j shifted by `offset` (crop origin), OpenCV's unrefined corners.
void MarkerDetector::AppendObservation(int j, const cv::Point& offset,
                                       std::vector<MarkerObservation>* out) const {
  const Impl& im = *impl_;
  MarkerObservation& obs = out->emplace_back();
  obs.id = im.cv_ids[j];
  for (int i = 0; i < 4; ++i)  // in double: no float rounding of the offset
    obs.corners[i] = Eigen::Vector2d(im.cv_corners[j][i].x + static_cast<double>(offset.x),
                                     im.cv_corners[j][i].y + static_cast<double>(offset.y));
}

// OpenCV's undecoded candidates shifted by `offset`, largest first (an outer contour before the
// nested ones of the same quad).
void MarkerDetector::KeepRejected(const cv::Point& offset) const {
  Impl& im = *impl_;
  im.rejected.clear();
  for (const auto& c : im.cv_rejected) {
    if (c.size() != 4) continue;
    auto& q = im.rejected.emplace_back();
    for (int i = 0; i < 4; ++i)
      q[i] = Eigen::Vector2d(c[i].x + static_cast<double>(offset.x),
                             c[i].y + static_cast<double>(offset.y));
  }
  std::sort(im.rejected.begin(), im.rejected.end(),
            [](const auto& a, const auto& b) { return QuadArea(a) > QuadArea(b); });
}

// (*out)[first..]: one detection per place (before refinement: a duplicate's edge-line fit would
// be wasted), then the chosen refinement on the full image.
void MarkerDetector::FinishObservations(const cv::Mat& gray, const Camera* camera, size_t first,
                                        std::vector<MarkerObservation>* out) const {
  Impl& im = *impl_;
  im.overlaps_merged +=
      ResolveOverlaps(gray, im.bits, im.options.inverted, first, out, &im.overlap_scratch).merged;
  im.rescued_last = 0;
  if (im.options.refinement != CornerRefinement::kEdgeLines) return;
  size_t w = first;
  for (size_t k = first; k < out->size(); ++k) {
    MarkerObservation& obs = (*out)[k];
    const MarkerBits* bits = obs.id < static_cast<int>(im.bits.size()) ? &im.bits[obs.id] : nullptr;
    if (!RefineCornersEdgeLines(gray, camera, bits, im.edge_options, &im.scratch, &obs.corners)) {
      // OpenCV's corners are kept only if its quad's modules verify: a decoded quad whose edges
      // cannot be fitted and whose modules disagree is a misplaced quad (seen: a 15 px marker
      // decoded from a contour 2.9 px off once the close-candidate filter was relaxed).
      if (bits && !ModulesVerify(gray, obs.corners, *bits, im.options.inverted)) {
        ++im.unverified;
        continue;
      }
      ++im.edge_fallbacks;  // keeps OpenCV's corners
    } else if (bits && !IdentityHolds(gray, obs.corners, im.modules, obs.id, im.options.inverted)) {
      // A wrong id decoded from a blurred small quad (4 samples per module): at the fitted
      // corners another marker of the dictionary fits the modules better. Only at fitted corners:
      // at OpenCV's rough ones a true marker can fail it (paper-r0.9: 1 of 267 unrefined, 6 of
      // 267 with SUBPIX), so the other refinements keep OpenCV's verdict.
      ++im.wrong_ids;
      continue;
    }
    if (w != k) (*out)[w] = obs;
    ++w;
  }
  out->resize(w);
  RescueRejected(gray, camera, first, out);
  if (!im.options.model_fit) return;
  const float* lut = edge_internal::ResponseTable(im.edge_options, &im.scratch);
  for (size_t k = first; k < out->size(); ++k) {
    MarkerObservation& obs = (*out)[k];
    if (obs.id >= static_cast<int>(im.bits.size())) continue;
    if (FitMarkerModel(gray, camera, im.bits[obs.id], lut, im.options.model, &im.model_scratch,
                       &obs.corners))
      ++im.model_fits;
    else
      ++im.model_fit_failures;
  }
}

// OpenCV 4.6 reads a candidate's bits at 4 px per module from a nearest-neighbour warp with no
// cell margin (int(0.13 x 4) = 0 px), so on 10-15 px markers it rejects true ones whose module
// centres read cleanly (paper-r1.3: 45 of the 47 markers OpenCV 5.0's small set-up finds and
// we did not were such rejected candidates, 31 of them with 0 modules off at 5 bilinear samples
// per module). Each rejected quad at a place no detection holds is read again from its module
// centres (DecodeModules) within OpenCV's own error allowance, then edge-line fitted and kept
// only if it verifies at the fitted corners (RescueVerifies: as a tracked marker does, or within
// OpenCV's allowance) and no other reading fits better (IdentityHolds).
void MarkerDetector::RescueRejected(const cv::Mat& gray, const Camera* camera, size_t first,
                                    std::vector<MarkerObservation>* out) const {
  Impl& im = *impl_;
  const size_t decoded = out->size();
  if (!im.options.rescue_rejected && !im.options.rescue_clear) return;
  for (const auto& q : im.rejected) {
    bool taken = false;
    for (size_t k = first; k < out->size() && !taken; ++k) taken = SamePlace((*out)[k].corners, q);
    if (taken) continue;
    const ModuleDecode d = DecodeModules(gray, q, im.modules, im.options.inverted);
    if (!d.valid || d.errors > im.rescue_max_errors) continue;
    MarkerObservation obs;
    obs.id = d.id;
    for (int i = 0; i < 4; ++i) obs.corners[i] = q[(i + d.rotation) % 4];
    const MarkerBits& bits = im.bits[d.id];
    if (!RefineCornersEdgeLines(gray, camera, &bits, im.edge_options, &im.scratch, &obs.corners))
      continue;
    if (!im.options.rescue_rejected && !im.scratch.last_levels_clear) continue;
    int within_allowance = 0;
    if (!RescueVerifies(gray, obs.corners, bits, &within_allowance) ||
        !IdentityHolds(gray, obs.corners, im.modules, d.id, im.options.inverted))
      continue;
    im.rescued_within_allowance += within_allowance;
    out->push_back(obs);
  }
  im.rescued_last = static_cast<int>(out->size() - decoded);
  im.rescued += im.rescued_last;
}

// A rescued quad verifies at its fitted corners as a tracked marker does (at most 1 module off,
// at the edge-line contrast), or as OpenCV itself accepts a decoded candidate: border and inner
// modules off within its allowance (border_allowance / inner_allowance). The second is what
// 8 x 8-module markers of 13-15 px need: at ~1.8 px per module under the blur an isolated module
// reads wrong at 5 bilinear samples even at the exact corners (paper-r1.3, 6X6_250: all 29
// markers OpenCV 5.0's small set-up found and the rescue lost had 2-10 modules off at the fitted
// corners, 1-7 at the true ones, and the right id decoded). Either polarity if inverted.
// *within_allowance: 1 if only the second held.
bool MarkerDetector::RescueVerifies(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& c,
                                    const MarkerBits& bits, int* within_allowance) const {
  const Impl& im = *impl_;
  const ModuleCheckSummary check = CheckModules(gray, c, bits);
  const ModuleCheckSummary inv = im.options.inverted ? check.Inverted() : ModuleCheckSummary{};
  bool tracked = false, opencv = false;
  for (const ModuleCheckSummary* m : {&check, &inv}) {
    if (!m->valid || m->contrast < im.edge_options.min_contrast) continue;
    tracked = tracked || m->errors <= 1;
    opencv = opencv ||
             (m->border_errors <= im.border_allowance && m->InnerErrors() <= im.inner_allowance);
  }
  *within_allowance = !tracked && opencv ? 1 : 0;
  return tracked || opencv;
}

bool MarkerDetector::RefinePredicted(const cv::Mat& gray, const Camera* camera, int id,
                                     const std::array<Eigen::Vector2d, 4>& predicted,
                                     int max_module_errors,
                                     std::vector<MarkerObservation>* out) const {
  CV_Assert(gray.type() == CV_8UC1);
  const Impl& im = *impl_;
  if (im.options.refinement != CornerRefinement::kEdgeLines) return false;
  if (id < 0 || id >= static_cast<int>(im.bits.size())) return false;
  std::array<Eigen::Vector2d, 4> c = predicted;
  if (!RefineCornersEdgeLines(gray, camera, &im.bits[id], im.edge_options, &im.scratch, &c))
    return false;
  // The full frame's limits, the same px as a region search keeps (DetectInRegion).
  double perimeter = 0.0;
  for (int i = 0; i < 4; ++i) perimeter += (c[(i + 1) % 4] - c[i]).norm();
  const auto [min_px, max_px] = FullFramePerimeterPx(*im.params, gray);
  if (perimeter < min_px || perimeter > max_px) return false;
  if (!ModulesVerifyWithContrast(gray, c, im.bits[id], im.options.inverted, max_module_errors,
                                 im.edge_options.min_contrast))
    return false;
  out->push_back({id, c});
  return true;
}

int MarkerDetector::model_fits() const { return impl_->model_fits; }
int MarkerDetector::model_fits_declined() const { return impl_->model_fit_failures; }

int MarkerDetector::edge_line_fallbacks() const { return impl_->edge_fallbacks; }
int MarkerDetector::overlaps_merged() const { return impl_->overlaps_merged; }
int MarkerDetector::unverified_dropped() const { return impl_->unverified; }
int MarkerDetector::wrong_ids_dropped() const { return impl_->wrong_ids; }
int MarkerDetector::rejected_rescued() const { return impl_->rescued; }
int MarkerDetector::rescued_within_allowance() const { return impl_->rescued_within_allowance; }
const cv::aruco::DetectorParameters& MarkerDetector::aruco_parameters() const {
  return *impl_->params;
}
int MarkerDetector::border_allowance() const { return impl_->border_allowance; }
int MarkerDetector::inner_allowance() const { return impl_->inner_allowance; }

}  // namespace mct
