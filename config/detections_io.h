// Input format B, detections in JSON Lines (docs/formats.md): a header line, then one frame set
// per line. Errors name the file, the line number and what is wrong.
#pragma once

#include <string>

#include "core/geometry/result.h"
#include "core/markers/detection.h"

namespace mct {

struct DetectionsReadSummary {
  int lines = 0;
  int frames = 0;
  int skipped_detections = 0;  // e.g. NaN corners, unknown camera: skipped with a warning
  std::vector<std::string> warnings;  // at most a few, then counted
};

Result<DetectionSession> ReadDetections(const std::string& path,
                                        DetectionsReadSummary* summary = nullptr);
Status WriteDetections(const std::string& path, const DetectionSession& session);
// The header / one frame line as JSON text (no newline), for streaming writers.
std::string DetectionsHeaderLine(const DetectionSession& session);
std::string DetectionsFrameLine(const DetectionSession& session, const FrameSet& frame);

}  // namespace mct
