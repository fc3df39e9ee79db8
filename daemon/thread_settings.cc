#include "daemon/thread_settings.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <spdlog/spdlog.h>

namespace mct::daemon {

void ApplyThreadSettings(const std::string& who, const std::string& name, std::optional<int> cpu,
                         std::optional<int> rt_priority) {
  (void)pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
  if (cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(*cpu, &set);
    if (int e = pthread_setaffinity_np(pthread_self(), sizeof(set), &set); e != 0)
      spdlog::warn("{}: cannot pin the thread to cpu {}: {}", who, *cpu, std::strerror(e));
  }
  if (rt_priority) {
    sched_param sp{};
    sp.sched_priority = *rt_priority;
    if (int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0)
      spdlog::warn("{}: cannot set SCHED_FIFO priority {}: {} (LimitRTPRIO / CAP_SYS_NICE)", who,
                   *rt_priority, std::strerror(e));
  }
}

namespace {

// This process's thread ids (/proc/self/task), sorted.
std::vector<pid_t> ThreadIds() {
  std::vector<pid_t> ids;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task", ec))
    ids.push_back(static_cast<pid_t>(std::atoi(e.path().filename().c_str())));
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace

ThreadsStartedHere::ThreadsStartedHere() : before_(ThreadIds()) {}

int ThreadsStartedHere::Apply(const std::string& who, const std::string& name,
                              std::optional<int> rt_priority) const {
  std::vector<pid_t> started;
  const std::vector<pid_t> now = ThreadIds();
  std::set_difference(now.begin(), now.end(), before_.begin(), before_.end(),
                      std::back_inserter(started));
  for (const pid_t tid : started) {
    // What pthread_setname_np does for another thread of the process.
    std::ofstream("/proc/self/task/" + std::to_string(tid) + "/comm") << name.substr(0, 15);
    if (!rt_priority) continue;
    sched_param sp{};
    sp.sched_priority = *rt_priority;
    if (sched_setscheduler(tid, SCHED_FIFO, &sp) != 0)  // a thread id: that thread only
      spdlog::warn("{}: cannot set SCHED_FIFO priority {}: {} (LimitRTPRIO / CAP_SYS_NICE)", who,
                   *rt_priority, std::strerror(errno));
  }
  return static_cast<int>(started.size());
}

}  // namespace mct::daemon
