// ChArUco intrinsics, see intrinsics_calib.h. OpenCV 4.6's aruco API (it changes in 4.7, like
// core/markers/dictionary.h says).
#include "tools/intrinsics_calib.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>

#include "core/markers/dictionary.h"

namespace mct {
namespace {

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string part;
  std::istringstream in(s);
  while (std::getline(in, part, sep)) out.push_back(part);
  if (!s.empty() && s.back() == sep) out.push_back("");
  return out;
}

bool ParsePositiveInt(const std::string& s, int* v) {
  if (s.empty() || s.size() > 4 || s.find_first_not_of("0123456789") != std::string::npos)
    return false;
  *v = std::stoi(s);
  return *v > 0;
}

bool ParseLengthM(const std::string& s, double* v) {
  if (s.empty() || s.find_first_not_of("0123456789.eE-+") != std::string::npos) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*v) && *v > 0.0;
}

cv::Ptr<cv::aruco::CharucoBoard> MakeBoard(const CharucoBoardSpec& b) {
  return cv::aruco::CharucoBoard::create(b.columns, b.rows, static_cast<float>(b.square),
                                         static_cast<float>(b.marker),
                                         GetDictionary(b.dictionary_id));
}

struct BoardView {
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
};

// Markers, then the chessboard corners between them (sub-pixel, OpenCV's cornerSubPix).
BoardView DetectBoard(const cv::Mat& gray, const cv::Ptr<cv::aruco::CharucoBoard>& board) {
  BoardView v;
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  std::vector<int> marker_ids;
  auto params = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(gray, board->dictionary, marker_corners, marker_ids, params, rejected);
  if (marker_ids.empty()) return v;
  cv::aruco::refineDetectedMarkers(gray, board, marker_corners, marker_ids, rejected);
  cv::Mat corners, ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, board, corners, ids);
  if (ids.empty()) return v;
  corners.reshape(2, 1).copyTo(v.corners);
  ids.reshape(1, 1).copyTo(v.ids);
  return v;
}

// Which image regions no used corner reached, in words (the verdict's "cover ..." part).
std::string MissingRegions(const std::vector<std::vector<int>>& seen) {
  const int rows = static_cast<int>(seen.size()), cols = static_cast<int>(seen[0].size());
  std::vector<std::string> missing;
  auto empty_block = [&](int r0, int r1, int c0, int c1) {  // any empty cell in the block
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c)
        if (!seen[r][c]) return true;
    return false;
  };
  const int qr = std::max(1, rows / 3), qc = std::max(1, cols / 3);
  if (empty_block(0, qr, 0, qc)) missing.push_back("top-left");
  if (empty_block(0, qr, cols - qc, cols)) missing.push_back("top-right");
  if (empty_block(rows - qr, rows, 0, qc)) missing.push_back("bottom-left");
  if (empty_block(rows - qr, rows, cols - qc, cols)) missing.push_back("bottom-right");
  std::string out;
  for (size_t i = 0; i < missing.size(); ++i)
    out += (i == 0 ? "" : (i + 1 == missing.size() ? " and " : ", ")) + missing[i];
  if (!out.empty()) return "the " + out + " corner" + (missing.size() > 1 ? "s" : "");
  if (empty_block(qr, rows - qr, qc, cols - qc)) return "the centre";
  return "the edges";
}

}  // namespace

std::string CharucoBoardSpec::ToString() const {
  char buf[160];
  std::snprintf(buf, sizeof buf, "charuco:%dx%d:%.6g:%.6g:DICT_%s", columns, rows, square, marker,
                dictionary.c_str());
  return buf;
}

Result<CharucoBoardSpec> ParseCharucoBoardSpec(const std::string& spec) {
  const std::string form =
      "expected charuco:COLSxROWS:SQUARE:MARKER:DICT, e.g. charuco:5x7:0.04:0.03:DICT_4X4_50 "
      "(squares, lengths in m)";
  const auto f = Split(spec, ':');
  auto bad = [&](const std::string& why) {
    return MakeError("--board '" + spec + "': " + why + "; " + form);
  };
  if (f.size() != 5 || f[0] != "charuco") return bad("not a ChArUco board");
  CharucoBoardSpec b;
  const auto x = Split(f[1], 'x');
  if (x.size() != 2 || !ParsePositiveInt(x[0], &b.columns) || !ParsePositiveInt(x[1], &b.rows))
    return bad("squares '" + f[1] + "' are not COLSxROWS");
  if (b.columns < 2 || b.rows < 2 || b.columns > 100 || b.rows > 100)
    return bad("a board has 2..100 squares a side");
  if (!ParseLengthM(f[2], &b.square)) return bad("square side '" + f[2] + "' is not a length");
  if (!ParseLengthM(f[3], &b.marker)) return bad("marker side '" + f[3] + "' is not a length");
  if (!(b.marker < b.square)) return bad("the marker must be smaller than the square");
  const auto id = DictionaryIdFromName(f[4]);
  if (!id) return bad("unknown dictionary '" + f[4] + "'");
  b.dictionary_id = *id;
  b.dictionary = DictionaryName(*id);
  const int markers = b.columns * b.rows / 2;
  const int available = GetDictionary(*id)->bytesList.rows;
  if (markers > available)
    return bad("the board needs " + std::to_string(markers) + " markers, DICT_" + b.dictionary +
               " has " + std::to_string(available));
  return b;
}

bool IntrinsicsOptions::Check(std::string* why) const {
  if (min_corners_per_view < 4) return (*why = "min_corners_per_view must be >= 4", false);
  if (min_views < 3) return (*why = "min_views must be >= 3", false);
  if (coverage_columns < 3 || coverage_rows < 3) return (*why = "coverage grid >= 3x3", false);
  return true;
}

namespace {

std::vector<cv::Point3d> ObjectPoints(const BoardView& v,
                                      const cv::Ptr<cv::aruco::CharucoBoard>& board) {
  std::vector<cv::Point3d> out;
  for (int id : v.ids) {
    const cv::Point3f p = board->chessboardCorners[id];
    out.emplace_back(p.x, p.y, p.z);
  }
  return out;
}

struct Fit {
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  double rms = 0.0;
};

// calibrateCameraCharuco (pinhole-radtan, k1 k2 p1 p2 k3) or cv::fisheye::calibrate on the same
// corners (calibrateCameraCharuco is pinhole only). Throws cv::Exception when OpenCV gives up.
Fit Calibrate(const std::vector<BoardView>& views, const cv::Ptr<cv::aruco::CharucoBoard>& board,
              cv::Size size, CameraModel model) {
  Fit f;
  f.K = cv::Mat::eye(3, 3, CV_64F);
  if (model == CameraModel::kPinholeRadTan) {
    std::vector<cv::Mat> corners, ids;
    for (const auto& v : views) {
      corners.push_back(cv::Mat(v.corners, true));
      ids.push_back(cv::Mat(v.ids, true));
    }
    f.rms =
        cv::aruco::calibrateCameraCharuco(corners, ids, board, size, f.K, f.D, f.rvecs, f.tvecs);
    return f;
  }
  std::vector<std::vector<cv::Point3d>> object;
  std::vector<std::vector<cv::Point2d>> image;
  for (const auto& v : views) {
    object.push_back(ObjectPoints(v, board));
    image.emplace_back(v.corners.begin(), v.corners.end());
  }
  f.D = cv::Mat::zeros(4, 1, CV_64F);
  const int flags = cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW;
  f.rms = cv::fisheye::calibrate(
      object, image, size, f.K, f.D, f.rvecs, f.tvecs, flags,
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
  return f;
}

// Drops corners whose reprojection error is far above the typical one (a corner cornerSubPix
// pulled onto a marker edge, glare, a bent board), then views left with too few corners.
// Returns the number of corners dropped.
int RejectOutliers(const Fit& f, const cv::Ptr<cv::aruco::CharucoBoard>& board, CameraModel model,
                   int min_corners, std::vector<BoardView>* views) {
  std::vector<std::vector<double>> err(views->size());
  std::vector<double> all;
  for (size_t i = 0; i < views->size(); ++i) {
    const BoardView& v = (*views)[i];
    std::vector<cv::Point2d> proj;
    const auto obj = ObjectPoints(v, board);
    if (model == CameraModel::kPinholeRadTan)
      cv::projectPoints(obj, f.rvecs[i], f.tvecs[i], f.K, f.D, proj);
    else
      cv::fisheye::projectPoints(obj, proj, f.rvecs[i], f.tvecs[i], f.K, f.D);
    for (size_t j = 0; j < v.corners.size(); ++j) {
      err[i].push_back(std::hypot(proj[j].x - v.corners[j].x, proj[j].y - v.corners[j].y));
      all.push_back(err[i].back());
    }
  }
  if (all.empty()) return 0;
  std::nth_element(all.begin(), all.begin() + all.size() / 2, all.end());
  const double limit = std::max(0.5, 4.0 * all[all.size() / 2]);
  int dropped = 0;
  std::vector<BoardView> kept;
  for (size_t i = 0; i < views->size(); ++i) {
    BoardView k;
    for (size_t j = 0; j < err[i].size(); ++j) {
      if (err[i][j] > limit) {
        ++dropped;
        continue;
      }
      k.corners.push_back((*views)[i].corners[j]);
      k.ids.push_back((*views)[i].ids[j]);
    }
    if (static_cast<int>(k.ids.size()) >= min_corners) kept.push_back(std::move(k));
  }
  *views = std::move(kept);
  return dropped;
}

}  // namespace

Result<IntrinsicsSummary> CalibrateIntrinsics(const std::vector<cv::Mat>& images,
                                              const std::vector<std::string>& names,
                                              const CharucoBoardSpec& spec,
                                              const IntrinsicsOptions& o,
                                              const std::string& camera_id) {
  std::string why;
  if (!o.Check(&why)) return MakeError("intrinsics options: " + why);
  if (images.empty()) return MakeError("no images");
  const cv::Size size = images[0].size();
  IntrinsicsSummary s;
  s.images = static_cast<int>(images.size());
  const auto board = MakeBoard(spec);
  std::vector<BoardView> used;
  for (size_t i = 0; i < images.size(); ++i) {
    if (images[i].size() != size || images[i].type() != CV_8UC1)
      return MakeError(names[i] + ": image is " + std::to_string(images[i].cols) + "x" +
                       std::to_string(images[i].rows) + ", the first is " +
                       std::to_string(size.width) + "x" + std::to_string(size.height) +
                       " (one camera's images have one size)");
    BoardView v = DetectBoard(images[i], board);
    if (v.ids.empty()) continue;
    ++s.views_with_board;
    if (static_cast<int>(v.ids.size()) < o.min_corners_per_view) continue;
    used.push_back(std::move(v));
  }
  const std::string board_name = spec.ToString();
  if (s.views_with_board == 0)
    return MakeError("no ChArUco board " + board_name + " found in any of the " +
                     std::to_string(s.images) + " images (check --board: squares, dictionary)");
  s.views_used = static_cast<int>(used.size());
  if (s.views_used < o.min_views)
    return MakeError("too few views: " + std::to_string(s.views_used) + " of " +
                     std::to_string(s.images) +
                     " images show >= " + std::to_string(o.min_corners_per_view) +
                     " board corners, need >= " + std::to_string(o.min_views) +
                     " (record more, from varied angles)");
  std::vector<std::vector<int>> seen(o.coverage_rows, std::vector<int>(o.coverage_columns, 0));
  for (const auto& v : used) {
    s.corners_used += static_cast<int>(v.ids.size());
    for (const auto& p : v.corners) {
      const int c = std::clamp(static_cast<int>(p.x * o.coverage_columns / size.width), 0,
                               o.coverage_columns - 1);
      const int r =
          std::clamp(static_cast<int>(p.y * o.coverage_rows / size.height), 0, o.coverage_rows - 1);
      seen[r][c] = 1;
    }
  }
  int cells = 0;
  for (const auto& row : seen) cells += static_cast<int>(std::count(row.begin(), row.end(), 1));
  s.coverage = static_cast<double>(cells) / (o.coverage_rows * o.coverage_columns);
  Fit fit;
  try {
    fit = Calibrate(used, board, size, o.model);
    // One robust pass: refit without the outlying corners if enough views remain.
    std::vector<BoardView> kept = used;
    const int dropped = RejectOutliers(fit, board, o.model, o.min_corners_per_view, &kept);
    if (dropped > 0 && static_cast<int>(kept.size()) >= o.min_views) {
      fit = Calibrate(kept, board, size, o.model);
      s.corners_rejected = dropped;
      s.views_used = static_cast<int>(kept.size());
    }
  } catch (const cv::Exception& e) {
    return MakeError("OpenCV calibration failed (" + e.err +
                     "): the views may be too alike; record more, tilted both ways");
  }
  s.rms_px = fit.rms;
  const cv::Mat& K = fit.K;
  const cv::Mat D = fit.D.reshape(1, 1);
  s.camera.id = camera_id;
  s.camera.width = size.width;
  s.camera.height = size.height;
  s.camera.model = o.model;
  s.camera.params = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                     K.at<double>(1, 2)};
  for (int i = 0; i < NumDistortionParams(o.model) && i < D.cols; ++i)
    s.camera.params[4 + i] = D.at<double>(0, i);
  if (!s.camera.Check(&why)) return MakeError("calibration gave an invalid camera: " + why);
  char buf[96];
  if (!(s.rms_px <= o.good_rms_px)) {
    std::snprintf(buf, sizeof buf, "poor fit: RMS %.2f px > %.2f px", s.rms_px, o.good_rms_px);
    s.verdict = std::string(buf) + "; check focus, motion blur and that the board is flat";
  } else if (s.coverage < o.good_coverage) {
    s.verdict = "more views needed: cover " + MissingRegions(seen) + " of the image";
  } else {
    s.verdict = "good";
  }
  return s;
}

}  // namespace mct
