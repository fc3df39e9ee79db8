// mctrackd: the live tracking service. Reads its YAML config (docs/daemon.md), streams the
// cameras, tracks every configured object and publishes poses over LCM (docs/lcm.md).
// Exit codes: 0 clean stop, 1 configuration / start-up error (one line on stderr), 2 usage.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <opencv2/core/utility.hpp>

#include "daemon/daemon_config.h"
#include "daemon/service.h"
#include "daemon/signals.h"

namespace {

// journald reads "<N>" syslog priority prefixes on stderr (SyslogLevelPrefix=yes, the default);
// under systemd (JOURNAL_STREAM set) lines carry them and no time stamp of our own.
class SyslogPriorityFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    static constexpr char kPrio[] = {'7', '7', '6', '4', '3', '2', '6'};
    dest.push_back('<');
    dest.push_back(kPrio[static_cast<int>(msg.level)]);
    dest.push_back('>');
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<SyslogPriorityFlag>();
  }
};

spdlog::level::level_enum ToSpd(mct::LogLevel l) {
  switch (l) {
    case mct::LogLevel::kTrace:
      return spdlog::level::trace;
    case mct::LogLevel::kDebug:
      return spdlog::level::debug;
    case mct::LogLevel::kInfo:
      return spdlog::level::info;
    case mct::LogLevel::kWarn:
      return spdlog::level::warn;
    case mct::LogLevel::kError:
      return spdlog::level::err;
  }
  return spdlog::level::info;
}

void SetUpLogging() {
  auto logger = std::make_shared<spdlog::logger>("mctrackd",
                                                 std::make_shared<spdlog::sinks::stderr_sink_mt>());
  auto formatter = std::make_unique<spdlog::pattern_formatter>();
  if (std::getenv("JOURNAL_STREAM")) {
    formatter->add_flag<SyslogPriorityFlag>('*').set_pattern("%*%v");
  } else {
    formatter->set_pattern("%Y-%m-%d %H:%M:%S.%e mctrackd %l: %v");
  }
  logger->set_formatter(std::move(formatter));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

int Fail(const std::string& message) {
  std::fprintf(stderr, "mctrackd: error: %s\n", message.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  // SIGTERM/SIGINT/SIGHUP are blocked since before main (daemon/signals.h); from here on the
  // signal thread takes them: a stop during start-up exits 0 with a log line.
  SetUpLogging();
  mct::daemon::Signals& signals = mct::daemon::Signals::Start();
  CLI::App app{
      "mctrackd - live multi-camera marker tracking service: cameras -> marker detection -> "
      "fused 6-DoF tracker -> poses on LCM.\nRun by systemd (mctrackd.service, Type=notify): "
      "SIGTERM stops, SIGHUP reloads the calibration file named in the config (a bad file is "
      "rejected and the running calibration kept). Configuration keys: docs/daemon.md; messages: "
      "docs/lcm.md."};
  std::string config, check_config, log_level;
  double run_for = 0.0;
  app.add_option("--config", config, "Configuration file (YAML), e.g. /etc/mctrack/mctrackd.yaml");
  app.add_option("--check-config", check_config,
                 "Validate this configuration (and its calibration), print a summary, exit");
  app.add_option("--run-for", run_for,
                 "Stop by itself after this many seconds (default: run until "
                 "SIGTERM / SIGINT)")
      ->check(CLI::PositiveNumber);
  app.add_option("--log-level", log_level,
                 "Override the config's log_level: trace, debug, info, "
                 "warn, error");
  app.set_version_flag("--version", "mctrackd 0.1.0");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (config.empty() == check_config.empty()) {
    std::fprintf(stderr, "mctrackd: give exactly one of --config FILE or --check-config FILE\n");
    return 2;
  }
  if (!check_config.empty() && (run_for > 0.0 || !log_level.empty())) {  // would be ignored
    std::fprintf(stderr,
                 "mctrackd: --run-for and --log-level apply to --config, not to "
                 "--check-config\n");
    return 2;
  }
  mct::daemon::TestStartPause("config");
  auto options = mct::ReadDaemonConfig(check_config.empty() ? config : check_config);
  if (!options.ok()) return Fail(options.error().message);
  if (!check_config.empty()) {
    std::printf("%s: OK: %zu cameras, %zu objects, calibration %s\n", check_config.c_str(),
                options->cameras.size(), options->objects.size(),
                options->calibration_path.c_str());
    return 0;
  }
  spdlog::level::level_enum level = ToSpd(options->log_level);
  if (!log_level.empty()) {
    level = spdlog::level::from_str(log_level == "warn" ? "warning" : log_level);
    if (level == spdlog::level::off) return Fail("--log-level: unknown level '" + log_level + "'");
  }
  spdlog::set_level(level);

  // Parallelism is one detection thread per camera; OpenCV's own worker pool would only add
  // threads that spin (measured: 0.5-0.7 s CPU per 10 s at 60 Hz) and compete with them.
  cv::setNumThreads(1);
  mct::daemon::TestStartPause("service");
  auto service = mct::daemon::Service::Create(*options);
  if (!service.ok()) return Fail(service.error().message);
  mct::daemon::TestStartPause("run");
  mct::daemon::ServiceRunOptions run;
  run.run_for_s = run_for;
  run.signals = &signals;
  const int code = (*service)->Run(run);
  // An abandoned thread (a reload's read, a camera call blocked in its driver) may wake under
  // the static destructors: end without them.
  if ((*service)->reload_abandoned() || (*service)->cameras_abandoned()) {
    spdlog::default_logger()->flush();
    std::fflush(nullptr);
    std::_Exit(code);
  }
  return code;
}
