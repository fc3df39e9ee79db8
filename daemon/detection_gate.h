// Cap on concurrently running detections (config `threads`): each camera keeps its own detection
// thread, and at most `slots` of them detect at once (0 = no cap); the rest wait for a slot.
// Also records the most detections seen running at once, for the stop summary and tests.
// Thread-safe; borrowed by the detection workers, owned by the Service (outlives them).
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <semaphore>

namespace mct::daemon {

class DetectionGate {
 public:
  explicit DetectionGate(int slots) : slots_(slots), free_(slots > 0 ? slots : 0) {}
  DetectionGate(const DetectionGate&) = delete;
  DetectionGate& operator=(const DetectionGate&) = delete;

  // Waits for a slot; false if `quit` became true first (the caller then stops). Polls quit
  // every 20 ms so that a stop never waits for another camera's detection.
  bool Enter(const std::atomic<bool>& quit) {
    if (slots_ > 0)
      while (!free_.try_acquire_for(std::chrono::milliseconds(20)))
        if (quit.load(std::memory_order_relaxed)) return false;
    const int now = active_.fetch_add(1, std::memory_order_relaxed) + 1;
    int seen = max_active_.load(std::memory_order_relaxed);
    while (now > seen && !max_active_.compare_exchange_weak(seen, now)) {
    }
    return true;
  }
  void Leave() {
    active_.fetch_sub(1, std::memory_order_relaxed);
    if (slots_ > 0) free_.release();
  }
  // Leaves on scope exit (also if the detection throws).
  struct Held {
    DetectionGate* gate;
    ~Held() { gate->Leave(); }
  };
  int slots() const { return slots_; }
  int max_active() const { return max_active_.load(std::memory_order_relaxed); }

 private:
  const int slots_;
  std::counting_semaphore<256> free_;
  std::atomic<int> active_{0};
  std::atomic<int> max_active_{0};
};

}  // namespace mct::daemon
