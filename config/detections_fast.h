// Fast path for the common, well-formed detections frame line (a strict subset of JSON parsed
// without a DOM). Anything unusual returns false and the caller falls back to the full JSON
// parser, which produces the precise error or warning; so the fast path never decides validity.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/markers/detection.h"

namespace mct::config_internal {

struct RawFrameLine {
  int64_t frame = 0;
  int64_t t_ns = 0;
  // (camera id, detections) in file order.
  std::vector<std::pair<std::string, std::vector<MarkerObservation>>> cameras;
};

// True only if `line` is {"frame": int, "t_ns": int, "cameras": {id: [{"id": int >= 0,
// "corners": [[x, y] x 4]}...]}} with finite corners, no escapes and no other keys.
bool FastParseFrameLine(std::string_view line, RawFrameLine* out);

}  // namespace mct::config_internal
