// After `mctrack recalibrate --install` / `mctrack rollback`: ask the running mctrackd that uses
// the config to reload (SIGHUP, its reload signal, docs/daemon.md) and wait until its 1 Hz
// status (tracker_status_t on the config's LCM url) reports the installed file's calibration id.
// The service is found by --pid, or else among the processes named mctrackd whose --config is
// the same file (same device and inode, a relative path taken from the process's working
// directory); under systemd that is the unit's main process too (its ExecStart names the config).
#pragma once

#include <string>
#include <vector>

#include "config/lcm_config.h"

namespace mct::tools {

struct ReloadOptions {
  std::string config;  // the mctrackd config
  int pid = 0;         // > 0: signal this process, no search
  double timeout_s = 15.0;
  LcmOptions lcm;
};

enum class ReloadOutcome {
  kNoService,  // none running with this config: nothing to reload
  kReloaded,   // the status reports the expected id
  kNotSeen,    // signalled, but the id did not come within the timeout (or cannot be listened to)
  kFailed,     // could not signal
};

// Processes named mctrackd running with this config.
std::vector<int> FindServices(const std::string& config);

// Signals and waits, printing what happens (progress on stderr, the outcome on stdout).
ReloadOutcome ReloadAndWait(const ReloadOptions& o, const std::string& expected_id,
                            std::string* message);

}  // namespace mct::tools
