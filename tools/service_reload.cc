#include "tools/service_reload.h"

#include <dirent.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <lcm/lcm-cpp.hpp>

#include "core/base/printable_text.h"
#include "tools/listen_print.h"

namespace mct::tools {
namespace {

std::string ReadSmall(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// The --config argument of a command line (NUL-separated), "" if none.
std::string ConfigArgument(const std::string& cmdline) {
  std::vector<std::string> args;
  for (size_t at = 0; at < cmdline.size();) {
    const size_t end = cmdline.find('\0', at);
    args.push_back(cmdline.substr(at, end == std::string::npos ? std::string::npos : end - at));
    if (end == std::string::npos) break;
    at = end + 1;
  }
  for (size_t i = 1; i < args.size(); ++i) {
    if (args[i] == "--config" && i + 1 < args.size()) return args[i + 1];
    if (args[i].rfind("--config=", 0) == 0) return args[i].substr(9);
  }
  return "";
}

bool SameFile(const std::string& a, const struct stat& b) {
  struct stat sa {};
  return ::stat(a.c_str(), &sa) == 0 && sa.st_dev == b.st_dev && sa.st_ino == b.st_ino;
}

struct StatusWait {
  std::string latest_id;
  long messages = 0;
  void OnStatus(const lcm::ReceiveBuffer* rb, const std::string&) {
    mctrack::tracker_status_t m;
    if (!DecodeStatus(rb->data, rb->data_size, &m)) return;
    latest_id = m.calibration_id;
    ++messages;
  }
};

}  // namespace

std::vector<int> FindServices(const std::string& config) {
  std::vector<int> out;
  struct stat want {};
  if (::stat(config.c_str(), &want) != 0) return out;
  DIR* d = ::opendir("/proc");
  if (!d) return out;
  while (const dirent* e = ::readdir(d)) {
    const std::string pid = e->d_name;
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    const std::string proc = "/proc/" + pid;
    std::string comm = ReadSmall(proc + "/comm");
    if (comm != "mctrackd\n") continue;
    std::string arg = ConfigArgument(ReadSmall(proc + "/cmdline"));
    if (arg.empty()) continue;
    if (arg[0] != '/') {
      std::error_code ec;
      const auto cwd = std::filesystem::read_symlink(proc + "/cwd", ec);
      if (ec) continue;
      arg = (cwd / arg).string();
    }
    if (SameFile(arg, want)) out.push_back(std::stoi(pid));
  }
  ::closedir(d);
  return out;
}

ReloadOutcome ReloadAndWait(const ReloadOptions& o, const std::string& expected_id,
                            std::string* message) {
  std::vector<int> pids;
  if (o.pid > 0)
    pids.push_back(o.pid);
  else
    pids = FindServices(o.config);
  if (pids.empty()) {
    *message = "no mctrackd is running with " + o.config + ": installed, nothing to reload";
    return ReloadOutcome::kNoService;
  }
  // Listen before the signal: the first status after the reload is not missed.
  const bool can_listen = o.lcm.url.rfind("memq://", 0) != 0;
  std::unique_ptr<lcm::LCM> lcm;
  StatusWait wait;
  if (can_listen) {
    lcm = std::make_unique<lcm::LCM>(o.lcm.url);
    if (!lcm->good()) lcm.reset();
    if (lcm) lcm->subscribe(RegexEscape(o.lcm.status_channel), &StatusWait::OnStatus, &wait);
  }
  for (int pid : pids) {
    if (::kill(pid, SIGHUP) != 0) {
      *message =
          "cannot signal mctrackd (pid " + std::to_string(pid) + "): " + std::strerror(errno) +
          (errno == EPERM ? " (run as its user or root, or `systemctl reload mctrackd`)" : "");
      return ReloadOutcome::kFailed;
    }
    std::printf("asked mctrackd (pid %d) to reload (SIGHUP)\n", pid);
  }
  std::fflush(stdout);
  if (!lcm) {
    *message = "cannot listen to the service's status on '" + PrintableText(o.lcm.url) +
               "' (memq:// is in-process only, or the url did not open): the reload is not "
               "confirmed; see the service's log";
    return ReloadOutcome::kNotSeen;
  }
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  double last_print = -1.0;
  for (;;) {
    const double t = std::chrono::duration<double>(Clock::now() - start).count();
    if (wait.latest_id == expected_id) {
      std::fprintf(stderr, "\n");
      char secs[32];
      std::snprintf(secs, sizeof secs, "%.2f", t);
      *message = "mctrackd reports calibration " + expected_id + " (after " + secs + " s)";
      return ReloadOutcome::kReloaded;
    }
    if (t >= o.timeout_s) break;
    if (t - last_print >= 1.0) {
      last_print = t;
      std::fprintf(stderr, "\rwaiting for mctrackd to report calibration %s: %.0f of %.0f s, %s",
                   expected_id.c_str(), t, o.timeout_s,
                   wait.messages == 0 ? "no status received yet"
                                      : ("running " + PrintableText(wait.latest_id)).c_str());
    }
    lcm->handleTimeout(100);
  }
  std::fprintf(stderr, "\n");
  char secs[32];
  std::snprintf(secs, sizeof secs, "%.1f", o.timeout_s);
  *message = "mctrackd did not report calibration " + expected_id + " within " + secs + " s (" +
             (wait.messages == 0
                  ? "no status message on " + PrintableText(o.lcm.status_channel) + " at " +
                        PrintableText(o.lcm.url)
                  : "it still runs " + PrintableText(wait.latest_id) +
                        ": the reload did not happen or was rejected, see the service's log") +
             ")";
  return ReloadOutcome::kNotSeen;
}

}  // namespace mct::tools
