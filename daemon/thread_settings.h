// Scheduling of the pipeline's own threads: the CPU a thread is pinned to and its SCHED_FIFO
// priority (cameras[i].cpu / rt_priority for a detection thread, tracker.rt_priority for the
// tracker thread, node.rt_priority for the scale-out threads; docs/daemon.md). Called by the
// thread itself at its start; a library's own threads through ThreadsStartedHere.
#pragma once

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace mct::daemon {

// Names the calling thread (`name`, cut to the kernel's 15 characters: top -H, perf, ps -L
// show it), pins it to `cpu` and makes it SCHED_FIFO at `rt_priority` when given. A setting
// refused (no CAP_SYS_NICE, above the unit's LimitRTPRIO, no such CPU) is warned about, naming
// `who`; the thread runs on without it.
void ApplyThreadSettings(const std::string& who, const std::string& name, std::optional<int> cpu,
                         std::optional<int> rt_priority);

// The threads a library starts inside a call of ours, which we cannot set up from inside:
// LCM's receive thread (started by an instance's first subscribe, at the caller's SCHED_OTHER,
// it reads the socket and queues each message for handle()). Made before the call, Apply()
// after it names each thread of this process started in between and makes it SCHED_FIFO at
// `rt_priority` when given (warned about as above when refused). Only for calls made while no
// other thread of the process starts threads (the service's set-up).
class ThreadsStartedHere {
 public:
  ThreadsStartedHere();
  // Returns how many threads were started since the constructor.
  int Apply(const std::string& who, const std::string& name, std::optional<int> rt_priority) const;

 private:
  std::vector<pid_t> before_;  // sorted thread ids (/proc/self/task)
};

}  // namespace mct::daemon
