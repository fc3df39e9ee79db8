// Cap on concurrently running detections (config `threads`): each camera keeps its own detection
// thread, and at most `slots` of them detect at once (0 = no cap); the rest wait for a slot.
// Also records the most detections seen running at once, for the stop summary and tests.
// A mutex + condition variable, not std::counting_semaphore: GCC 12's can miss a wake-up (a
// waiter then sleeps with a slot free until its timeout). Without a cap no lock is taken: every
// camera's detection thread enters at each trigger, and on SCHED_FIFO threads a contended mutex
// costs the waiter a whole other detection (it is woken while both cores run detections, and
// equal-priority FIFO threads are not preempted): 1-3.6 ms before a detection started, tens of
// times per run (docs/benchmarks.md, scale-out, "set phases"). Thread-safe; borrowed by the
// detection workers, owned by the Service (outlives them).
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
    if (slots_ <= 0) {  // no cap: counted only, lock-free
      RecordActive(active_.fetch_add(1, std::memory_order_relaxed) + 1);
      return true;
    }
    std::unique_lock<std::mutex> lock(mu_);
    while (active_.load(std::memory_order_relaxed) >= slots_) {
      if (quit.load(std::memory_order_relaxed)) return false;
      freed_.wait_for(lock, std::chrono::milliseconds(20));
      heartbeat->store(now_ns(), std::memory_order_relaxed);
    }
    RecordActive(active_.fetch_add(1, std::memory_order_relaxed) + 1);
    return true;
  }
  void Leave() {
    if (slots_ <= 0) {
      active_.fetch_sub(1, std::memory_order_relaxed);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      active_.fetch_sub(1, std::memory_order_relaxed);
    }
    freed_.notify_one();
  }
  // Leaves on scope exit.
  struct Held {
    DetectionGate* gate;
    ~Held() { gate->Leave(); }
  };
  int slots() const { return slots_; }
  int max_active() const { return max_active_.load(std::memory_order_relaxed); }
  // Whether Enter/Leave take the mutex (a cap is set): tests.
  bool locks() const { return slots_ > 0; }

 private:
  void RecordActive(int n) {
    int m = max_active_.load(std::memory_order_relaxed);
    while (n > m && !max_active_.compare_exchange_weak(m, n, std::memory_order_relaxed)) {
    }
  }
  const int slots_;
  std::mutex mu_;  // with a cap: the waiters' condition
  std::condition_variable freed_;
  std::atomic<int> active_{0};
  std::atomic<int> max_active_{0};
};

}  // namespace mct::daemon
