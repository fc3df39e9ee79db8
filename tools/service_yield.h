// `mctrack recalibrate` beside a running mctrackd (docs/maintenance.md): its per-frame work uses
// every core by default (MapperOptions::geometry_threads 0), and the service's detection threads
// are SCHED_OTHER at nice 0, so an equal share would delay the service's frames. When the
// service's control socket answers, recalibrate lowers its own priority before it starts a
// thread.
#pragma once

#include "core/base/result.h"

namespace mct::tools {

// recalibrate's nice value beside the service.
constexpr int kYieldNice = 10;

// Raises every thread of the process (the calling one and those that exist already, e.g. a
// library's started at load) to at least nice `nice` (at most 19; a higher value is kept); the
// threads created afterwards inherit it (on Linux the nice value is per thread). Returns the
// calling thread's value now.
Result<int> LowerPriority(int nice = kYieldNice);

}  // namespace mct::tools
