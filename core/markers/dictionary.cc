// Dictionary names <-> OpenCV 4.6 predefined ids. The only file that names cv::aruco's
// dictionary API, so the 4.7 change (cv::aruco::getPredefinedDictionary returns by value) stays
// here.
#include "core/markers/dictionary.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cstdint>
#include <map>
#include <mutex>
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

// Each id's n x n bits in its four quarter turns, as masks (n <= 7: <= 49 bits).
std::vector<std::array<uint64_t, 4>> TurnMasks(const cv::aruco::Dictionary& d) {
  std::vector<std::array<uint64_t, 4>> out(d.bytesList.rows);
  for (int id = 0; id < d.bytesList.rows; ++id) {
    cv::Mat b =
        cv::aruco::Dictionary::getBitsFromByteList(d.bytesList.rowRange(id, id + 1), d.markerSize);
    for (int turn = 0; turn < 4; ++turn) {
      uint64_t m = 0;
      for (int i = 0; i < b.rows * b.cols; ++i)
        if (b.at<unsigned char>(i / b.cols, i % b.cols)) m |= uint64_t{1} << i;
      out[id][turn] = m;
      cv::rotate(b, b, cv::ROTATE_90_CLOCKWISE);
    }
  }
  return out;
}

// The bit errors a dictionary's codes can correct: floor((d - 1) / 2), d its minimum distance
// between two ids in any quarter turn or between an id and its own turns. OpenCV 4.6 ships its
// AprilTag dictionaries with maxCorrectionBits 0 (so one wrong bit rejects a marker; on 4 cm
// 36h11 markers at 1.3 m it decoded 3 of the 120 that 5.0 finds, docs/benchmarks.md); 4.7+ ship
// 2 / 4 / 4 / 5 for 16h5 / 25h9 / 36h10 / 36h11, which is what this gives. The ArUco families'
// stored values are already this. Computed once per dictionary (36h11: ~1.4 M popcounts).
int CorrectableBits(int dictionary_id, const cv::aruco::Dictionary& d) {
  static std::mutex mutex;
  static std::map<int, int> known;
  const std::lock_guard<std::mutex> lock(mutex);
  if (auto it = known.find(dictionary_id); it != known.end()) return it->second;
  const auto masks = TurnMasks(d);
  int dmin = d.markerSize * d.markerSize;
  for (size_t a = 0; a < masks.size(); ++a) {
    for (int turn = 1; turn < 4; ++turn)
      dmin = std::min(dmin, std::popcount(masks[a][turn] ^ masks[a][0]));
    for (size_t b = a + 1; b < masks.size(); ++b)
      for (int turn = 0; turn < 4; ++turn)
        dmin = std::min(dmin, std::popcount(masks[a][turn] ^ masks[b][0]));
  }
  return known[dictionary_id] = std::max(0, (dmin - 1) / 2);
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
  cv::Ptr<cv::aruco::Dictionary> d = cv::aruco::getPredefinedDictionary(dictionary_id);
  d->maxCorrectionBits = std::max(d->maxCorrectionBits, CorrectableBits(dictionary_id, *d));
  return d;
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
