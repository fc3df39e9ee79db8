// Input format B, detections in JSON Lines (docs/formats.md): a header line, then one frame set
// per line. Errors name the file, the line number and what is wrong.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/base/result.h"
#include "core/markers/detection.h"

namespace mct {

struct DetectionsReadSummary {
  int lines = 0;
  int frames = 0;
  int skipped_detections = 0;         // e.g. NaN corners, unknown camera: skipped with a warning
  std::vector<std::string> warnings;  // at most a few, then counted
  // Breakdown (added): detections kept, and why the skipped ones were skipped.
  int detections = 0;
  int skipped_unknown_camera = 0;  // listed under a camera id absent from the header
  int skipped_malformed = 0;       // not exactly 4 finite [x, y] corners, bad id
  int skipped_duplicate = 0;       // marker id listed twice for one camera: all copies dropped
  int warning_count = 0;           // total, including those not kept in `warnings`
};

Result<DetectionSession> ReadDetections(const std::string& path,
                                        DetectionsReadSummary* summary = nullptr);
// The same from a file's content (`name` stands for the path in messages), e.g. for the fuzzer.
Result<DetectionSession> ParseDetections(const std::string& name, std::string_view text,
                                         DetectionsReadSummary* summary = nullptr);
Status WriteDetections(const std::string& path, const DetectionSession& session);
// The header / one frame line as JSON text (no newline), for streaming writers.
std::string DetectionsHeaderLine(const DetectionSession& session);
std::string DetectionsFrameLine(const DetectionSession& session, const FrameSet& frame);

}  // namespace mct
