// Bounded multi-producer / single-consumer queue between pipeline stages (detection threads ->
// tracker thread). Fixed capacity ring allocated once; items are swapped in and out, so a
// payload's vectors keep their capacity as long as the consumer hands back what it swaps out
// (the tracker thread does not: it keeps each payload with its frame set, docs/daemon.md).
// Drop policy: Push never blocks the producer; when the ring is full the OLDEST item is
// dropped (counted). Stop() wakes the consumer; after Stop, Pop drains then returns false.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

namespace mct::daemon {

template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(int capacity) : ring_(capacity) {}

  void Push(T&& item) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopped_) return;
      if (size_ == static_cast<int>(ring_.size())) {  // full: drop the oldest
        head_ = (head_ + 1) % static_cast<int>(ring_.size());
        --size_;
        ++dropped_;
      }
      std::swap(ring_[(head_ + size_) % static_cast<int>(ring_.size())], item);
      ++size_;
      ++pushed_;
    }
    ready_.notify_one();
  }

  // Waits at most timeout_ns; on success swaps the oldest item into *out.
  bool PopFor(T* out, int64_t timeout_ns) {
    std::unique_lock<std::mutex> lock(mu_);
    ready_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                    [&] { return size_ > 0 || stopped_; });
    if (size_ == 0) return false;
    std::swap(*out, ring_[head_]);
    head_ = (head_ + 1) % static_cast<int>(ring_.size());
    --size_;
    return true;
  }

  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopped_ = true;
    }
    ready_.notify_all();
  }
  int size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return size_;
  }
  uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mu_);
    return dropped_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable ready_;
  std::vector<T> ring_;
  int head_ = 0;
  int size_ = 0;
  bool stopped_ = false;
  uint64_t pushed_ = 0;
  uint64_t dropped_ = 0;
};

}  // namespace mct::daemon
