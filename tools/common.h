// Shared pieces of the mctrack subcommands: one-line errors with trustworthy exit codes and a
// progress bar on stderr (redrawn in place on a terminal, a line per 10% otherwise).
#pragma once

#include <chrono>
#include <cstdio>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace mct::tools {

// Exit codes: 0 success, 1 bad input or failed job (one line on stderr), 2 usage error (CLI11),
// 3 recalibration written but its certificate says failed (core/mapping/certificate.h); 4
// installed but the service did not confirm it (tools/install_command.h).
constexpr int kExitFailure = 1;
constexpr int kExitCertificateFailed = 3;

int Fail(const std::string& command, const std::string& message);

// Runs `worker` on `threads` threads (<= 0: all cores) and joins them. The worker must not let
// an exception escape (no exception crosses a thread).
void RunOnThreads(int threads, const std::function<void()>& worker);

class Progress {
 public:
  Progress(std::string label, long total);
  void Update(long done);
  void Done();

 private:
  std::string label_;
  long total_;
  int last_decile_ = -1;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

// Subcommands. Each registers itself and returns a pointer to its exit code slot.
void RegisterSimulate(CLI::App& app, int* exit_code);
void RegisterDetect(CLI::App& app, int* exit_code);
void RegisterRecalibrate(CLI::App& app, int* exit_code);
void RegisterReport(CLI::App& app, int* exit_code);
void RegisterImport(CLI::App& app, int* exit_code);         // import caliscope, transfer-error
void RegisterListen(CLI::App& app, int* exit_code);         // live LCM poses of mctrackd
void RegisterMarkers(CLI::App& app, int* exit_code);        // printable marker sheets
void RegisterIntrinsics(CLI::App& app, int* exit_code);     // ChArUco camera intrinsics
void RegisterRecord(CLI::App& app, int* exit_code);         // record a session from the cameras
void RegisterSnapshot(CLI::App& app, int* exit_code);       // a camera image from mctrackd
void RegisterRollback(CLI::App& app, int* exit_code);       // restore the installed calibration
void RegisterInstallHealed(CLI::App& app, int* exit_code);  // install auto-heal's calibration
// RegisterAddObject: tools/cmd_objects.h (a new object, the installed rig fixed).

}  // namespace mct::tools
