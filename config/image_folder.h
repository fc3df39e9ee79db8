// Input layout A (the seed authors' dataset): DIR/<k>/calib.xml + DIR/<k>/<n>.png, camera folders
// sorted numerically (not in directory order), camera ids "cam<k>".
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/camera.h"

namespace mct {

// calib.xml: OpenCV FileStorage with image_width, image_height, camera_matrix (3x3),
// distortion_coefficients (5 for pinhole-radtan; 4 with camera_model "fisheye-equidistant").
Result<Camera> ReadCalibXml(const std::string& path, const std::string& camera_id);
Status WriteCalibXml(const std::string& path, const Camera& camera);

struct ImageFolderCamera {
  int index = 0;                          // folder number k
  Camera camera;                          // id "cam<k>"
  std::map<int64_t, std::string> frames;  // frame number -> image path
};

struct ImageFolder {
  std::string root;
  std::vector<ImageFolderCamera> cameras;  // sorted by index
  std::vector<int64_t> frame_numbers;      // union over cameras, ascending
  std::map<int64_t, int64_t> t_ns;         // optional DIR/timestamps.csv (frame,t_ns)
};

Result<ImageFolder> ReadImageFolder(const std::string& dir);

// DIR/timestamps.csv from its content (`path` names it in messages): header "frame,t_ns", then
// one "frame,t_ns" row per frame, each frame once.
Result<std::map<int64_t, int64_t>> ParseTimestampsCsv(const std::string& path,
                                                      std::string_view text);

}  // namespace mct
