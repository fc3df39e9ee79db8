#include "daemon/thread_settings.h"

#include <pthread.h>
#include <sched.h>

#include <cstring>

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

}  // namespace mct::daemon
