// systemd service-manager notification (sd_notify) and watchdog period. All calls are no-ops
// when NOTIFY_SOCKET is unset (the daemon run by hand or by tests without a harness).
#pragma once

#include <cstdint>
#include <string>

namespace mct::daemon {

class Notifier {
 public:
  Notifier();
  bool enabled() const { return enabled_; }
  // WatchdogSec of the unit (WATCHDOG_USEC for our pid), 0 when the watchdog is off.
  int64_t watchdog_period_ns() const { return watchdog_ns_; }
  void Ready();
  void Reloading();
  void Stopping();
  void Watchdog();
  void Status(const std::string& text);

 private:
  void Send(const std::string& state);
  bool enabled_ = false;
  int64_t watchdog_ns_ = 0;
};

}  // namespace mct::daemon
