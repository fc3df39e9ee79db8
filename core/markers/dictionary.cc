// Dictionary names <-> OpenCV 4.6 predefined ids. The only file that names cv::aruco's
// dictionary API, so the 4.7 change (cv::aruco::getPredefinedDictionary returns by value) stays
// here.
#include "core/markers/dictionary.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <utility>

namespace mct {
namespace {

constexpr std::array<std::pair<const char*, int>, 21> kDictionaries = {{
    {"4X4_50", cv::aruco::DICT_4X4_50},
    {"4X4_100", cv::aruco::DICT_4X4_100},
    {"4X4_250", cv::aruco::DICT_4X4_250},
    {"4X4_1000", cv::aruco::DICT_4X4_1000},
    {"5X5_50", cv::aruco::DICT_5X5_50},
    {"5X5_100", cv::aruco::DICT_5X5_100},
    {"5X5_250", cv::aruco::DICT_5X5_250},
    {"5X5_1000", cv::aruco::DICT_5X5_1000},
    {"6X6_50", cv::aruco::DICT_6X6_50},
    {"6X6_100", cv::aruco::DICT_6X6_100},
    {"6X6_250", cv::aruco::DICT_6X6_250},
    {"6X6_1000", cv::aruco::DICT_6X6_1000},
    {"7X7_50", cv::aruco::DICT_7X7_50},
    {"7X7_100", cv::aruco::DICT_7X7_100},
    {"7X7_250", cv::aruco::DICT_7X7_250},
    {"7X7_1000", cv::aruco::DICT_7X7_1000},
    {"ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
    {"APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
    {"APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
    {"APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
    {"APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
}};

std::string Upper(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return out;
}

}  // namespace

std::optional<int> DictionaryIdFromName(std::string_view name) {
  std::string key = Upper(name);
  if (key.rfind("DICT_", 0) == 0) key = key.substr(5);
  // "ARUCO_4X4_50" is how some recordings spell the classic ArUco families.
  if (key.rfind("ARUCO_", 0) == 0 && key != "ARUCO_ORIGINAL") key = key.substr(6);
  for (const auto& [n, id] : kDictionaries)
    if (Upper(n) == key) return id;
  return std::nullopt;
}

std::string DictionaryName(int dictionary_id) {
  for (const auto& [n, id] : kDictionaries)
    if (id == dictionary_id) return n;
  return "";
}

cv::Ptr<cv::aruco::Dictionary> GetDictionary(int dictionary_id) {
  return cv::aruco::getPredefinedDictionary(dictionary_id);
}

std::vector<MarkerBits> DictionaryBits(int dictionary_id) {
  const cv::Ptr<cv::aruco::Dictionary> d = GetDictionary(dictionary_id);
  std::vector<MarkerBits> bits(d->bytesList.rows);
  for (int id = 0; id < d->bytesList.rows; ++id) {
    const cv::Mat b = cv::aruco::Dictionary::getBitsFromByteList(d->bytesList.rowRange(id, id + 1),
                                                                 d->markerSize);
    bits[id].n = d->markerSize;
    bits[id].bits.assign(b.begin<unsigned char>(), b.end<unsigned char>());
  }
  return bits;
}

}  // namespace mct
