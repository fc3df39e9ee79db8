// `mctrack recalibrate SESSION --install [--config mctrackd.yaml]` and `mctrack rollback`: the
// maintenance loop's install step (docs/maintenance.md). The recalibration is checked (its
// certificate), put in the installed calibration's rig frame (tools/install_calibration.h),
// installed atomically next to the previous one (config/install_file.h), and the running
// mctrackd is asked to reload and watched until it reports the new calibration id
// (tools/service_reload.h).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "config/lcm_config.h"
#include "core/mapping/certificate.h"
#include "tools/install_calibration.h"

namespace mct::tools {

// Exit code: installed, but the service did not confirm the new calibration id.
constexpr int kExitNotReloaded = 4;

struct InstallArgs {
  bool install = false;
  std::string config = "/etc/mctrack/mctrackd.yaml";
  bool accept_failed = false;
  std::vector<std::string> align_on;
  bool new_frame = false;
  bool frame_on_poses = false;  // --frame-on-poses (install_trajectory.h)
  ToleranceOptions tolerance;   // --size-bias-bound
  int pid = 0;
  double reload_timeout_s = 15.0;
  bool no_reload = false;
};
// The install flags of `recalibrate` (also the reload flags of `rollback`: install = false).
void AddInstallFlags(CLI::App* sub, InstallArgs* a, bool recalibrate);

struct InstallTarget {
  LcmListenConfig config;
  std::string path;                      // the calibration the config names
  std::optional<Calibration> installed;  // none: a first install
  InstallTolerances tolerances;          // set by KeepInstalledFrame
};
// Reads the config and checks the target (no link, readable installed calibration) up front.
Result<InstallTarget> PrepareInstall(const InstallArgs& a);

Result<KeptFrame> KeepInstalledFrame(InstallTarget& target, const DetectionSession& session,
                                     const Certificate& cert, const InstallArgs& a,
                                     MapperResult* result);

// Installs result's calibration, then reload + wait unless --no-reload. The exit code.
// cmd: the subcommand named in messages.
int InstallAndReload(const InstallTarget& target, const InstallArgs& a, const MapperResult& result,
                     const KeptFrame* kept, const std::string& cmd = "recalibrate");
// The one install path (also `install-healed`'s): cal checked (valid, what the config names),
// content (cal's file, as installed) installed atomically with the previous kept, then reload +
// wait. how: the rig frame clause of the "installed" line.
int InstallContentAndReload(const InstallTarget& target, const InstallArgs& a,
                            const Calibration& cal, const std::string& content,
                            const std::string& how, const std::string& cmd);

}  // namespace mct::tools
