// mctrackd's signals from the first instruction: SIGTERM, SIGINT and SIGHUP are blocked before
// any library constructor or main runs (an .preinit_array entry; every thread inherits the
// mask) and taken by one thread (sigwait). During start-up a stop signal ends the process at
// once with exit 0 and the log line "stopping: SIGTERM during start-up" (start-up holds nothing
// the kernel does not release: files, memory, sockets); a SIGHUP then is kept for the service.
// Once the service supervises, every signal is queued for it (Wait).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>

namespace mct::daemon {

class Signals {
 public:
  // Starts the signal thread (first thing in main, after the logger is set up); once.
  static Signals& Start();
  // The service takes over: stop signals are queued for Wait instead of ending the process.
  void EndStartUp();
  // The next signal (SIGTERM, SIGINT, SIGHUP) within `timeout_ns`, or 0.
  int Wait(int64_t timeout_ns);

 private:
  Signals() = default;
  void Loop();

  // The one instance is never destroyed: the signal thread outlives main's static destructors.
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<int> queue_;  // signals for the service
  bool started_ = false;   // the service took over (EndStartUp)
};

// Test hook (docs/daemon.md): MCTRACKD_TEST_START_PAUSE="PHASE:S" pauses start-up S s at PHASE
// ("config": before the config and calibration are read, "service": before the cameras are
// opened, "run": before the pipeline's threads start, "streaming": cameras streaming, before
// the supervisor takes over), logging "test: start-up paused at PHASE".
void TestStartPause(const char* phase);

}  // namespace mct::daemon
