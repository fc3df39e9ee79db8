#include "daemon/notify.h"

#include <cstdlib>
#include <ctime>

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

namespace mct::daemon {

Notifier::Notifier() {
  enabled_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  uint64_t usec = 0;
  // unset_environment = 0: child processes are not started, nothing to hide from.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_ns_ = static_cast<int64_t>(usec) * 1000;
}

void Notifier::Send(const std::string& state) {
  if (!enabled_) return;
  const int r = sd_notify(0, state.c_str());
  if (r < 0) spdlog::warn("sd_notify({}) failed: error {}", state.substr(0, 20), -r);
}

void Notifier::Ready() { Send("READY=1"); }
void Notifier::Stopping() { Send("STOPPING=1"); }
void Notifier::Watchdog() { Send("WATCHDOG=1"); }
void Notifier::Status(const std::string& text) { Send("STATUS=" + text); }

void Notifier::Reloading() {
  // systemd >= 253 wants MONOTONIC_USEC with RELOADING=1 (Type=notify-reload); 252 ignores it.
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  const long long usec = static_cast<long long>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
  Send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec));
}

}  // namespace mct::daemon
