// The signal thread of mctrackd (see signals.h).
#include "daemon/signals.h"

#include <signal.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

#include <spdlog/spdlog.h>

namespace mct::daemon {
namespace {

sigset_t HandledSignals() {
  sigset_t set;
  sigemptyset(&set);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&set, s);
  return set;
}

// Runs before the shared libraries' constructors and main (executables only): a SIGTERM from
// here on is pending until the signal thread takes it, never the default action.
void BlockSignalsFirst(int, char**, char**) {
  const sigset_t set = HandledSignals();
  sigprocmask(SIG_BLOCK, &set, nullptr);
}
__attribute__((section(".preinit_array"),
               used)) void (*const kBlockSignalsFirst)(int, char**, char**) = &BlockSignalsFirst;

const char* Name(int sig) {
  return sig == SIGTERM ? "SIGTERM" : sig == SIGINT ? "SIGINT" : "SIGHUP";
}

}  // namespace

Signals& Signals::Start() {
  static Signals* signals = [] {
    const sigset_t set = HandledSignals();
    pthread_sigmask(SIG_BLOCK, &set, nullptr);  // also when preinit did not run (tests)
    auto* s = new Signals();                    // lives as long as the process
    std::thread([s] { s->Loop(); }).detach();
    return s;
  }();
  return *signals;
}

void Signals::Loop() {
  const sigset_t set = HandledSignals();
  while (true) {
    int sig = 0;
    if (sigwait(&set, &sig) != 0) continue;
    std::unique_lock lock(mu_);
    if (!started_ && sig != SIGHUP) {
      spdlog::info("stopping: {} during start-up", Name(sig));
      spdlog::default_logger()->flush();
      std::fflush(stdout);
      std::_Exit(0);  // main is mid-start-up: no destructor may run under it
    }
    if (!started_) spdlog::info("SIGHUP during start-up: the calibration is reloaded once running");
    queue_.push_back(sig);
    cv_.notify_all();
  }
}

void Signals::EndStartUp() {
  std::lock_guard lock(mu_);
  started_ = true;
}

int Signals::Wait(int64_t timeout_ns) {
  std::unique_lock lock(mu_);
  if (!cv_.wait_for(lock, std::chrono::nanoseconds(timeout_ns), [this] { return !queue_.empty(); }))
    return 0;
  const int sig = queue_.front();
  queue_.pop_front();
  return sig;
}

void TestStartPause(const char* phase) {
  const char* v = std::getenv("MCTRACKD_TEST_START_PAUSE");
  if (v == nullptr) return;
  const std::string spec = v, want = std::string(phase) + ":";
  if (spec.rfind(want, 0) != 0) return;
  const double s = std::atof(spec.c_str() + want.size());
  spdlog::info("test: start-up paused at {} for {} s", phase, s);
  std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

}  // namespace mct::daemon
