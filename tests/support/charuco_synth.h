// Synthetic ChArUco calibration views for tests of mctrack intrinsics: the board drawn by
// cv::aruco::CharucoBoard::draw on white paper, seen by a camera of known intrinsics (its
// distortion included: each supersampled pixel's ray is traced to the board plane) from varied
// poses, Gaussian-blurred, INTER_AREA down-sampled and given seeded noise.
// Pixel centres are at integer coordinates (as in OpenCV's calibration).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "core/geometry/camera.h"

namespace mct::test {

struct CharucoSynthOptions {
  Camera camera;  // the truth; 8-bit gray images of its size
  int columns = 5, rows = 7;
  double square = 0.04, marker = 0.03;  // m
  int dictionary_id = 0;                // cv::aruco::DICT_4X4_50
  int views = 20;
  double min_distance = 0.32, max_distance = 0.5;  // m, camera to board centre
  double max_tilt_deg = 40.0;
  int supersample = 3;
  double blur_sigma_px = 0.7;
  double noise_sigma = 2.0;  // grey levels
  uint32_t seed = 1;
};

// A camera like a small machine-vision one: 640x480, f 620 px, slight radtan distortion.
Camera CharucoTestCamera(CameraModel model = CameraModel::kPinholeRadTan);

std::vector<cv::Mat> RenderCharucoViews(const CharucoSynthOptions& options);

// Writes DIR/<folder>/<n>.png (layout A, no calib.xml) for `views`.
void WriteCharucoSession(const std::string& dir, int folder, const std::vector<cv::Mat>& views);

}  // namespace mct::test
