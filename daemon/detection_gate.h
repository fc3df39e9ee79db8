// Cap on concurrently running detections (config `threads`): each camera keeps its own detection
// thread, and at most `slots` of them detect at once (0 = no cap); the rest wait for a slot.
// Also records the most detections seen running at once, for the stop summary and tests.
// A mutex + condition variable, not std::counting_semaphore: GCC 12's can miss a wake-up (a
// waiter then sleeps with a slot free until its timeout). Thread-safe; borrowed by the detection
// workers, owned by the Service (outlives them).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace mct::daemon {

class DetectionGate {
 public:
  explicit DetectionGate(int slots) : slots_(slots) {}
  DetectionGate(const DetectionGate&) = delete;
  DetectionGate& operator=(const DetectionGate&) = delete;

  // Waits for a slot; false if `quit` became true first (the caller then stops). Wakes every
  // 20 ms to check quit and to store now_ns() into *heartbeat: a thread waiting for a slot is
  // alive, not stalled (the supervisor's watchdog reads the heartbeat).
  template <typename Clock>
  bool Enter(const std::atomic<bool>& quit, std::atomic<int64_t>* heartbeat, Clock now_ns) {
    std::unique_lock<std::mutex> lock(mu_);
    while (slots_ > 0 && active_ >= slots_) {
      if (quit.load(std::memory_order_relaxed)) return false;
      freed_.wait_for(lock, std::chrono::milliseconds(20));
      heartbeat->store(now_ns(), std::memory_order_relaxed);
    }
    ++active_;
    if (active_ > max_active_) max_active_ = active_;
    return true;
  }
  void Leave() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      --active_;
    }
    freed_.notify_one();
  }
  // Leaves on scope exit.
  struct Held {
    DetectionGate* gate;
    ~Held() { gate->Leave(); }
  };
  int slots() const { return slots_; }
  int max_active() const {
    std::lock_guard<std::mutex> lock(mu_);
    return max_active_;
  }

 private:
  const int slots_;
  mutable std::mutex mu_;
  std::condition_variable freed_;
  int active_ = 0;
  int max_active_ = 0;
};

}  // namespace mct::daemon
