// Scheduling of the pipeline's own threads: the CPU a thread is pinned to and its SCHED_FIFO
// priority (cameras[i].cpu / rt_priority for a detection thread, tracker.rt_priority for the
// tracker thread; docs/daemon.md). Called by the thread itself at its start.
#pragma once

#include <optional>
#include <string>

namespace mct::daemon {

// Names the calling thread (`name`, cut to the kernel's 15 characters: top -H, perf, ps -L
// show it), pins it to `cpu` and makes it SCHED_FIFO at `rt_priority` when given. A setting
// refused (no CAP_SYS_NICE, above the unit's LimitRTPRIO, no such CPU) is warned about, naming
// `who`; the thread runs on without it.
void ApplyThreadSettings(const std::string& who, const std::string& name, std::optional<int> cpu,
                         std::optional<int> rt_priority);

}  // namespace mct::daemon
