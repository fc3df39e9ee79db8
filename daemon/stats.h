// Rolling window of durations for p50 / p99 in status messages. Written by one stage thread,
// read by the supervisor once a second; a mutex guards the fixed ring (no allocation on Add).
#pragma once

#include <algorithm>
#include <cstdint>
#include <mutex>
#include <vector>

namespace mct::daemon {

class RollingStats {
 public:
  explicit RollingStats(int capacity = 1024) : ring_(capacity), scratch_(capacity) {}

  void Add(double value) {
    std::lock_guard<std::mutex> lock(mu_);
    ring_[next_] = value;
    next_ = (next_ + 1) % static_cast<int>(ring_.size());
    if (count_ < static_cast<int>(ring_.size())) ++count_;
  }

  struct Percentiles {
    double p50 = 0.0, p99 = 0.0, max = 0.0;
    int count = 0;
  };
  // Percentiles of the values added since the last call (at most the ring's capacity); the
  // window is cleared. Supervisor thread only.
  Percentiles TakeWindow() {
    int n;
    {
      std::lock_guard<std::mutex> lock(mu_);
      n = count_;
      for (int i = 0; i < n; ++i)
        scratch_[i] = ring_[(next_ - n + i + ring_.size()) % ring_.size()];
      count_ = 0;
    }
    Percentiles p;
    p.count = n;
    if (n == 0) return p;
    auto at = [&](double q) {
      const int k = std::min(n - 1, static_cast<int>(q * n));
      std::nth_element(scratch_.begin(), scratch_.begin() + k, scratch_.begin() + n);
      return scratch_[k];
    };
    p.p50 = at(0.5);
    p.p99 = at(0.99);
    p.max = *std::max_element(scratch_.begin(), scratch_.begin() + n);
    return p;
  }

 private:
  std::mutex mu_;
  std::vector<double> ring_;
  std::vector<double> scratch_;
  int next_ = 0;
  int count_ = 0;
};

}  // namespace mct::daemon
