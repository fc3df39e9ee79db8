// MarkerDetector: OpenCV 4.6 aruco candidates + decoding (the only file calling detectMarkers,
// whose API changes in 4.7), then the chosen corner refinement. Corners c0..c3 in OpenCV order.
#include "core/markers/detector.h"

#include <algorithm>
#include <numeric>

#include <opencv2/aruco.hpp>

#include "core/markers/dictionary.h"
#include "core/markers/edge_refine.h"

namespace mct {

std::optional<CornerRefinement> CornerRefinementFromName(const std::string& name) {
  if (name == "edge-lines") return CornerRefinement::kEdgeLines;
  if (name == "subpix") return CornerRefinement::kSubpix;
  if (name == "contour") return CornerRefinement::kContour;
  if (name == "none") return CornerRefinement::kNone;
  return std::nullopt;
}

bool MarkerDetectorOptions::Check(std::string* why) const {
  if (!DictionaryIdFromName(dictionary)) {
    if (why) *why = "unknown marker dictionary '" + dictionary + "'";
    return false;
  }
  if (!(min_perimeter_rate > 0.0 && min_perimeter_rate < 4.0)) {
    if (why) *why = "min_perimeter_rate must be in (0, 4)";
    return false;
  }
  std::string edge_why;
  if (!edge_lines.Check(&edge_why)) {
    if (why) *why = "edge_lines: " + edge_why;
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
  // Per-call buffers, kept to avoid reallocating (Detect is thread-compatible, not thread-safe).
  mutable std::vector<std::vector<cv::Point2f>> cv_corners;
  mutable std::vector<int> cv_ids;
  mutable std::vector<int> order;
  mutable EdgeLineScratch scratch;
  mutable int edge_fallbacks = 0;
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
  im.dictionary = GetDictionary(*DictionaryIdFromName(options.dictionary));
  im.params = cv::aruco::DetectorParameters::create();
  im.params->minMarkerPerimeterRate = options.min_perimeter_rate;
  im.params->detectInvertedMarker = options.detect_inverted;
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
  const int n = im.dictionary->markerSize;
  im.bits.resize(im.dictionary->bytesList.rows);
  for (int id = 0; id < im.dictionary->bytesList.rows; ++id) {
    const cv::Mat b = cv::aruco::Dictionary::getBitsFromByteList(
        im.dictionary->bytesList.rowRange(id, id + 1), n);
    im.bits[id].n = n;
    im.bits[id].bits.assign(b.begin<unsigned char>(), b.end<unsigned char>());
  }
  return det;
}

std::vector<MarkerObservation> MarkerDetector::Detect(const cv::Mat& gray,
                                                      const Camera* camera) const {
  CV_Assert(gray.type() == CV_8UC1);
  Impl& im = *impl_;
  im.cv_corners.clear();
  im.cv_ids.clear();
  cv::aruco::detectMarkers(gray, im.dictionary, im.cv_corners, im.cv_ids, im.params);
  im.order.resize(im.cv_ids.size());
  std::iota(im.order.begin(), im.order.end(), 0);
  // Stable by id, then by first corner so duplicates of an id come out deterministically.
  std::sort(im.order.begin(), im.order.end(), [&](int a, int b) {
    if (im.cv_ids[a] != im.cv_ids[b]) return im.cv_ids[a] < im.cv_ids[b];
    const cv::Point2f& pa = im.cv_corners[a][0];
    const cv::Point2f& pb = im.cv_corners[b][0];
    return pa.y != pb.y ? pa.y < pb.y : pa.x < pb.x;
  });
  std::vector<MarkerObservation> out(im.order.size());
  for (size_t k = 0; k < im.order.size(); ++k) {
    const int j = im.order[k];
    out[k].id = im.cv_ids[j];
    for (int i = 0; i < 4; ++i)
      out[k].corners[i] = Eigen::Vector2d(im.cv_corners[j][i].x, im.cv_corners[j][i].y);
    if (im.options.refinement != CornerRefinement::kEdgeLines) continue;
    const MarkerBits* bits =
        out[k].id < static_cast<int>(im.bits.size()) ? &im.bits[out[k].id] : nullptr;
    if (!RefineCornersEdgeLines(gray, camera, bits, im.edge_options, &im.scratch, &out[k].corners))
      ++im.edge_fallbacks;  // keeps OpenCV's corners
  }
  return out;
}

int MarkerDetector::edge_line_fallbacks() const { return impl_->edge_fallbacks; }

}  // namespace mct
