// Camera intrinsics from views of a ChArUco board (mctrack intrinsics): OpenCV 4.6's aruco
// detection and interpolateCornersCharuco, then calibrateCameraCharuco (pinhole-radtan) or
// cv::fisheye::calibrate on the same corners (fisheye-equidistant), with the image coverage of
// the corners and a plain verdict.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/base/result.h"
#include "core/geometry/camera.h"

namespace mct {

// "charuco:COLSxROWS:SQUARE:MARKER:DICT", lengths in m (the board's squares, not its markers,
// are COLS x ROWS), e.g. "charuco:5x7:0.04:0.03:DICT_4X4_50".
struct CharucoBoardSpec {
  int columns = 5;
  int rows = 7;
  double square = 0.04;  // m, side of a chessboard square
  double marker = 0.03;  // m, side of a marker's black square
  int dictionary_id = 0;
  std::string dictionary;  // canonical name, e.g. "4X4_50"
  std::string ToString() const;
};
Result<CharucoBoardSpec> ParseCharucoBoardSpec(const std::string& spec);

struct IntrinsicsOptions {
  CameraModel model = CameraModel::kPinholeRadTan;
  int min_corners_per_view = 6;  // a view with fewer board corners is not used
  int min_views = 8;             // fewer usable views: an error, not a calibration
  int coverage_columns = 8;      // image cells for the coverage figure
  int coverage_rows = 6;
  double good_rms_px = 1.0;     // verdict thresholds
  double good_coverage = 0.75;  // fraction of cells that saw a corner
  bool Check(std::string* why) const;
};

struct IntrinsicsSummary {
  Camera camera;             // id as given, model and size from the images
  double rms_px = 0.0;       // OpenCV's reprojection RMS over the used views
  double coverage = 0.0;     // fraction of image cells with at least one used corner
  int images = 0;            // images given
  int views_with_board = 0;  // images in which any board corner was found
  int views_used = 0;        // of them, those with >= min_corners_per_view corners
  int corners_used = 0;      // before the outlier pass
  int corners_rejected = 0;  // dropped as outliers (reprojection > max(0.5 px, 4x median))
  std::string verdict;       // "good" or what to do next
};

// `images` are 8-bit gray, all of one size; `names` (same length) only label errors.
Result<IntrinsicsSummary> CalibrateIntrinsics(const std::vector<cv::Mat>& images,
                                              const std::vector<std::string>& names,
                                              const CharucoBoardSpec& board,
                                              const IntrinsicsOptions& options,
                                              const std::string& camera_id);

}  // namespace mct
