#include "daemon/periodic_worker.h"

#include <chrono>
#include <optional>

#include "daemon/thread_settings.h"

namespace mct::daemon {

void PeriodicWorker::Start(const std::string& name, int64_t period_ns, std::function<void()> run,
                           std::function<void()> at_start) {
  Stop();  // at most one thread
  run_ = std::move(run);
  period_ns_ = period_ns;
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = false;
    // woken_ is kept: a wake-up before Start (or left by a Stop) is served by the new thread.
  }
  quit_flag_.store(false, std::memory_order_relaxed);
  thread_ = std::thread([this, name, at_start = std::move(at_start)] { Loop(name, at_start); });
}

void PeriodicWorker::Wake() {
  {
    // Under the mutex so that the thread cannot miss it between its check and its wait.
    std::lock_guard<std::mutex> lock(mu_);
    woken_ = true;
  }
  cv_.notify_one();
}

void PeriodicWorker::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
  }
  quit_flag_.store(true, std::memory_order_relaxed);
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void PeriodicWorker::Loop(const std::string& name, const std::function<void()>& at_start) {
  ApplyThreadSettings(name, name, std::nullopt, std::nullopt);  // names it, nothing else
  if (at_start) at_start();
  bool due = period_ns_ > 0;  // a periodic run starts at once
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    if (!due) {
      const auto ready = [this] { return quit_ || woken_; };
      if (period_ns_ > 0)
        cv_.wait_for(lock, std::chrono::nanoseconds(period_ns_), ready);
      else
        cv_.wait(lock, ready);
    }
    if (quit_) return;
    woken_ = false;
    due = false;
    lock.unlock();
    run_();
    lock.lock();
  }
}

}  // namespace mct::daemon
