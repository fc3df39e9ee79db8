// OpenCV predefined dictionaries by name. Wraps the aruco API (it changes in OpenCV 4.7).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/aruco.hpp>

#include "core/markers/edge_refine.h"  // MarkerBits

namespace mct {

// Accepts OpenCV's names with or without the DICT_ prefix, case-insensitive:
// "DICT_4X4_50", "4X4_50", "ARUCO_4X4_50" (alias), "DICT_APRILTAG_36h11", "APRILTAG_36h11", ...
std::optional<int> DictionaryIdFromName(std::string_view name);
// Canonical name without the prefix, e.g. "4X4_50", "APRILTAG_36h11", "ARUCO_ORIGINAL".
std::string DictionaryName(int dictionary_id);
cv::Ptr<cv::aruco::Dictionary> GetDictionary(int dictionary_id);
// Every marker's bits in canonical orientation, index = marker id.
std::vector<MarkerBits> DictionaryBits(int dictionary_id);

}  // namespace mct
