// One background thread of the service that runs a callable when woken (Wake) and, with a
// period, also at its start and then `period_ns` after the end of each run: the mutex, condition
// variable, quit flag and join that ClockMonitor, CameraHealer and Discovery shared.
// Stop: a pending wake-up is dropped, a run under way is finished (never interrupted), then the
// thread is joined; the join thus waits for at most one run of the callable, never a period. A
// callable that loops over queued work checks stopping() between items to end as soon.
// Threads: Wake from any thread (it never blocks on a run: the callable runs without the lock);
// Start / Stop from the owner's thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace mct::daemon {

class PeriodicWorker {
 public:
  PeriodicWorker() = default;
  PeriodicWorker(const PeriodicWorker&) = delete;
  PeriodicWorker& operator=(const PeriodicWorker&) = delete;
  ~PeriodicWorker() { Stop(); }

  // name: the thread's name (daemon/thread_settings.h, 15 characters); period_ns 0: runs only
  // when woken. at_start: run once on the new thread before anything else (its scheduling).
  void Start(const std::string& name, int64_t period_ns, std::function<void()> run,
             std::function<void()> at_start = {});
  void Wake();
  void Stop();  // joins; again or without Start: nothing
  // True from Stop to the next Start: for the callable's early exit.
  bool stopping() const { return quit_flag_.load(std::memory_order_relaxed); }

 private:
  void Loop(const std::string& name, const std::function<void()>& at_start);

  std::function<void()> run_;
  int64_t period_ns_ = 0;
  std::mutex mu_;
  std::condition_variable cv_;
  bool quit_ = false;   // under mu_
  bool woken_ = false;  // under mu_
  std::atomic<bool> quit_flag_{false};
  std::thread thread_;
};

}  // namespace mct::daemon
