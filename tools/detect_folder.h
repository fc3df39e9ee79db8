// Detection over a layout-A image folder (frames in parallel, one detector per thread), shared
// by `mctrack detect` and `mctrack recalibrate DIR`.
#pragma once

#include <map>
#include <string>

#include "core/base/result.h"
#include "core/markers/detection.h"
#include "core/markers/detector.h"

namespace mct::tools {

struct DetectFolderOptions {
  MarkerDetectorOptions detector;
  double marker_size = 0.0;
  std::map<int, double> marker_sizes;
  int threads = 0;  // 0: all cores
};

Result<DetectionSession> DetectImageFolder(const std::string& dir,
                                           const DetectFolderOptions& options);

// "17:0.025,18:0.03" -> {17: 0.025, 18: 0.03}
Result<std::map<int, double>> ParseMarkerSizes(const std::string& text);

}  // namespace mct::tools
