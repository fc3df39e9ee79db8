// Upper median of a sample (the element at index n / 2 once sorted; 0 for an empty one): the
// robust centre the mapper's certificate, its marker grouping and the evaluation report use.
#pragma once

#include <algorithm>
#include <vector>

namespace mct {

inline double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

// Lower median (index (n - 1) / 2 once sorted; 0 for an empty sample): of an even sample the
// smaller middle value, so that one bad value of two does not move it (the tracker's residuals).
inline double LowerMedian(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t h = (v.size() - 1) / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

}  // namespace mct
