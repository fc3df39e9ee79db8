#include "tools/service_yield.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

namespace mct::tools {
namespace {

// One thread's nice value raised to at least `nice`; its value after (a thread that ended
// meanwhile, ESRCH, is no error).
Result<int> RaiseNice(int tid, int nice) {
  errno = 0;
  const int now = getpriority(PRIO_PROCESS, static_cast<id_t>(tid));
  if (now == -1 && errno == ESRCH) return nice;
  if (now == -1 && errno != 0)
    return MakeError(std::string("getpriority: ") + std::strerror(errno));
  const int want = std::clamp(std::max(now, nice), -20, 19);
  if (want != now && setpriority(PRIO_PROCESS, static_cast<id_t>(tid), want) != 0 && errno != ESRCH)
    return MakeError(std::string("setpriority: ") + std::strerror(errno));
  return want;
}

}  // namespace

// nice 10 rather than SCHED_BATCH: under CFS, SCHED_BATCH keeps its nice value's weight and only
// gives up wakeup preemption, so on a core both want the service would still get half. At nice
// 10 the weight is 110 against nice 0's 1024: the service's threads get ~90 % of a contended
// core, while recalibrate still uses every idle one (the same threads and result, later).
Result<int> LowerPriority(int nice) {
  const int self = static_cast<int>(syscall(SYS_gettid));
  auto mine = RaiseNice(self, nice);
  if (!mine.ok()) return mine;
  // The threads that exist already (libraries' own, started at load): on Linux each has its own
  // nice value, and PRIO_PROCESS with a thread id sets that thread's.
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    const int tid = std::atoi(e.path().filename().c_str());
    if (tid <= 0 || tid == self) continue;
    if (auto r = RaiseNice(tid, nice); !r.ok()) return r;
  }
  return mine;
}

}  // namespace mct::tools
