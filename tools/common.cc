// Error reporting and progress display.
#include "tools/common.h"

#include <unistd.h>

#include <algorithm>
#include <thread>
#include <vector>

#include "core/base/printable_text.h"

namespace mct::tools {

// The message may quote file contents or names: escaped, so it is one line and no terminal
// escape sequence or invalid UTF-8 reaches the terminal.
int Fail(const std::string& command, const std::string& message) {
  std::fprintf(stderr, "mctrack %s: error: %s\n", command.c_str(), PrintableText(message).c_str());
  return kExitFailure;
}

void RunOnThreads(int threads, const std::function<void()>& worker) {
  const int n =
      threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int t = 0; t < n; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
}

Progress::Progress(std::string label, long total)
    : label_(std::move(label)),
      total_(total > 0 ? total : 1),
      tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

void Progress::Update(long done) {
  const double f = static_cast<double>(done) / total_;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100) && done < total_) return;
    last_draw_ = now;
    const int width = 30, filled = static_cast<int>(f * width);
    std::fprintf(stderr, "\r%-14s [%s%s] %3d%% %ld/%ld %.1fs", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 static_cast<int>(f * 100), done, total_, elapsed);
  } else {
    const int decile = static_cast<int>(f * 10);
    if (decile == last_decile_) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s: %d%% (%ld/%ld, %.1fs)\n", label_.c_str(), decile * 10, done, total_,
                 elapsed);
  }
}

void Progress::Done() {
  Update(total_);
  if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace mct::tools
