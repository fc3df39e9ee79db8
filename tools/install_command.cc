#include "tools/install_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <thread>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/calibration_validate.h"
#include "config/install_file.h"
#include "core/base/content_id.h"
#include "core/base/printable_text.h"
#include "tools/common.h"
#include "tools/service_reload.h"

namespace mct::tools {
namespace {

// MCTRACK_TEST_INSTALL_PAUSE_S=S (tests only): after each install step, its name on stderr and a
// pause of S s, for a kill to land on (tests/cli/install.sh).
InstallFileOptions FileOptionsFromEnv() {
  InstallFileOptions o;
  if (const char* v = std::getenv("MCTRACK_TEST_INSTALL_PAUSE_S")) {
    const double s = std::atof(v);
    o.after_step = [s](const char* step) {
      std::fprintf(stderr, "install step: %s\n", step);
      std::fflush(stderr);
      std::this_thread::sleep_for(std::chrono::duration<double>(s));
    };
  }
  return o;
}

Result<LcmListenConfig> ReadConfig(const std::string& path) {
  auto c = ReadLcmSection(path);
  if (!c.ok()) return MakeError("--config: " + c.error().message);
  if (c->calibration_path.empty())
    return MakeError("--config " + path + ": no 'calibration' key (the file to install into)");
  return c;
}

// Reload and wait, unless --no-reload; the exit code.
int Reload(const std::string& cmd, const InstallArgs& a, const LcmListenConfig& config,
           const std::string& id) {
  if (a.no_reload) {
    std::printf("not asking mctrackd to reload (--no-reload)\n");
    return 0;
  }
  ReloadOptions ro;
  ro.config = a.config;
  ro.pid = a.pid;
  ro.timeout_s = a.reload_timeout_s;
  ro.lcm = config.lcm;
  std::string message;
  const ReloadOutcome r = ReloadAndWait(ro, id, &message);
  if (r == ReloadOutcome::kNoService || r == ReloadOutcome::kReloaded) {
    std::printf("%s\n", message.c_str());
    return 0;
  }
  std::fprintf(stderr, "mctrack %s: error: %s, but %s\n", cmd.c_str(),
               cmd == "rollback" ? "restored" : "installed", message.c_str());
  return r == ReloadOutcome::kFailed ? kExitFailure : kExitNotReloaded;
}

}  // namespace

void AddInstallFlags(CLI::App* sub, InstallArgs* a, bool recalibrate) {
  if (recalibrate) {
    sub->add_flag("--install", a->install,
                  "Install the result as the calibration that --config names (kept in the "
                  "installed one's rig frame, the previous one kept as NAME.prev), then ask the "
                  "running mctrackd to reload and wait until it reports the new calibration id");
    sub->add_flag("--accept-failed", a->accept_failed,
                  "--install even when the certificate says failed (refused by default)");
    sub->add_option("--align-on", a->align_on,
                    "--install: keep the installed rig frame by aligning on these cameras "
                    "(comma separated), the ones you know did not move, instead of finding them")
        ->delimiter(',');
    sub->add_flag("--frame-on-poses", a->frame_on_poses,
                  "--install: keep the installed world frame where the object's poses are "
                  "(the session's frame sets posed with the installed calibration from the "
                  "unmoved cameras) instead of on the unmoved cameras' own poses, whose "
                  "distance along their axes a corner bias shifts");
    sub->add_option("--size-bias-bound", a->tolerance.size_bias,
                    "--install: how much larger or smaller (a fraction) the detector may see a "
                    "camera's markers in this recalibration than in the installed one (a corner "
                    "bias no residual shows); a camera's distance along its line of sight is "
                    "judged to that fraction of its working distance more than its other "
                    "components when the cameras that did not move are found")
        ->capture_default_str();
    sub->add_flag("--new-frame", a->new_frame,
                  "--install in the new calibration's own frame (its reference camera's) even "
                  "when the installed frame cannot be kept: poses will not be comparable");
  }
  sub->add_option("--config", a->config,
                  "mctrackd config: its 'calibration' is the file installed into, its lcm "
                  "section where the service's status is heard")
      ->capture_default_str();
  sub->add_option("--pid", a->pid,
                  "The mctrackd to signal (default: every process named mctrackd whose --config "
                  "is this config)");
  sub->add_option("--reload-timeout", a->reload_timeout_s,
                  "Seconds to wait for the service to report the new calibration id")
      ->capture_default_str();
  sub->add_flag("--no-reload", a->no_reload, "Install only; do not signal the service");
}

Result<InstallTarget> PrepareInstall(const InstallArgs& a) {
  if (!(a.reload_timeout_s > 0.0)) return MakeError("--reload-timeout must be > 0");
  if (a.new_frame && !a.align_on.empty())
    return MakeError("--new-frame and --align-on exclude each other");
  if (a.new_frame && a.frame_on_poses)
    return MakeError("--new-frame and --frame-on-poses exclude each other");
  if (std::string why; !a.tolerance.Check(&why)) return MakeError(why);
  auto c = ReadConfig(a.config);
  if (!c.ok()) return c.error();
  InstallTarget t;
  t.config = std::move(*c);
  t.path = t.config.calibration_path;
  auto exists = CheckInstallTarget(t.path);
  if (!exists.ok()) return MakeError("cannot install: " + exists.error().message);
  if (*exists) {
    auto cal = ReadCalibration(t.path);
    if (!cal.ok())
      return MakeError("the installed calibration cannot be read (" + cal.error().message +
                       "): its frame cannot be kept; move it away to install afresh");
    t.installed = std::move(*cal);
  }
  return t;
}

Result<KeptFrame> KeepInstalledFrame(InstallTarget& target, const DetectionSession& session,
                                     const Certificate& cert, const InstallArgs& a,
                                     MapperResult* result) {
  target.tolerances = TolerancesFromCertificate(session, *result, cert, a.tolerance);
  if (!target.installed) return KeptFrame{};  // first install: this calibration's frame
  KeepFrameOptions o;
  o.align_on = a.align_on;
  o.new_frame = a.new_frame;
  if (a.frame_on_poses) o.session = &session;
  return KeepFrame(*target.installed, target.tolerances, o, result);
}

namespace {

// mctrackd refuses a calibration without a camera or object its config names (and would not
// start with it): said before anything is installed.
std::string MissingForService(const LcmListenConfig& config, const Calibration& cal) {
  for (const std::string& id : config.camera_ids)
    if (cal.CameraIndex(id) < 0)
      return "the config's camera '" + PrintableText(id) + "' is not in the new calibration";
  for (const std::string& id : config.objects) {
    bool found = false;
    std::string names;
    for (const RigidObject& o : cal.objects) {
      found = found || o.id == id;
      names += (names.empty() ? "'" : ", '") + PrintableText(o.id) + "'";
    }
    if (!found)
      return "the config tracks object '" + PrintableText(id) + "', the new calibration maps " +
             (names.empty() ? "none" : names) + " (--object-id names it)";
  }
  // mctrackd refuses a marker id on two objects (each detection of it would be ambiguous).
  std::map<int, std::string> owner;
  for (const RigidObject& o : cal.objects)
    for (const MarkerPlacement& m : o.markers)
      if (auto [it, fresh] = owner.emplace(m.id, o.id); !fresh)
        return "marker " + std::to_string(m.id) + " is on both objects '" +
               PrintableText(it->second) + "' and '" + PrintableText(o.id) + "'";
  return "";
}

}  // namespace

int InstallAndReload(const InstallTarget& target, const InstallArgs& a, const MapperResult& result,
                     const KeptFrame* kept, const std::string& cmd) {
  const char* frame = !target.installed       ? "first install: its own rig frame"
                      : kept && kept->aligned ? "in the installed rig frame"
                                              : "in its own rig frame (--new-frame)";
  return InstallContentAndReload(target, a, result.calibration,
                                 CalibrationToYaml(result.calibration), frame, cmd);
}

int InstallContentAndReload(const InstallTarget& target, const InstallArgs& a,
                            const Calibration& cal, const std::string& content,
                            const std::string& how, const std::string& cmd) {
  if (std::string why = config_internal::ValidateCalibration(cal); !why.empty())
    return Fail(cmd, "not installed: the result is not a valid calibration: " + why);
  if (std::string why = MissingForService(target.config, cal); !why.empty())
    return Fail(cmd, "not installed: " + why + "; mctrackd could not use it");
  bool had_previous = false;
  if (auto st = InstallFile(target.path, content, FileOptionsFromEnv(), &had_previous); !st.ok())
    return Fail(cmd, "not installed: " + st.error().message);
  const std::string id = ContentId(content);
  std::printf("installed %s (calibration %s, %s)%s\n", target.path.c_str(), id.c_str(), how.c_str(),
              had_previous ? ("; previous kept as " + PreviousPath(target.path)).c_str() : "");
  std::fflush(stdout);
  return Reload(cmd, a, target.config, id);
}

namespace {

int Rollback(const InstallArgs& a) {
  const std::string cmd = "rollback";
  if (!(a.reload_timeout_s > 0.0)) return Fail(cmd, "--reload-timeout must be > 0");
  auto c = ReadConfig(a.config);
  if (!c.ok()) return Fail(cmd, c.error().message);
  const std::string& path = c->calibration_path;
  if (auto st = RollbackFile(path, FileOptionsFromEnv()); !st.ok())
    return Fail(cmd, st.error().message);
  auto bytes = ReadFileToString(path);
  if (!bytes.ok()) return Fail(cmd, bytes.error().message);
  const std::string id = ContentId(*bytes);
  std::printf("rolled back %s to the previous calibration %s (the replaced one is now %s)\n",
              path.c_str(), id.c_str(), PreviousPath(path).c_str());
  if (auto cal = ReadCalibration(path); !cal.ok())
    std::fprintf(stderr, "mctrack rollback: warning: the restored file does not read: %s\n",
                 cal.error().message.c_str());
  std::fflush(stdout);
  return Reload(cmd, a, *c, id);
}

}  // namespace

void RegisterRollback(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<InstallArgs>();
  CLI::App* sub = app.add_subcommand(
      "rollback",
      "Restore the calibration that the last `recalibrate --install` replaced: the file the "
      "config names and NAME.prev are exchanged in one atomic step (a second rollback undoes "
      "the first), then the running mctrackd is asked to reload and watched until it reports "
      "the restored calibration id. Exit 0 done (or no service running), 1 nothing to roll back "
      "or an error, 4 restored but the service did not confirm it.");
  AddInstallFlags(sub, a.get(), false);
  sub->callback([a, exit_code] { *exit_code = Rollback(*a); });
}

}  // namespace mct::tools
