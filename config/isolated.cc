// See isolated.h. The child only parses and writes: no threads of the parent run in it, and it
// leaves by _exit (no atexit handlers, no flush of the parent's stdio buffers).
#include "config/isolated.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>

namespace mct {
namespace {

void WriteAll(int fd, const std::string& s) {
  size_t done = 0;
  while (done < s.size()) {
    const ssize_t n = ::write(fd, s.data() + done, s.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += static_cast<size_t>(n);
  }
}

}  // namespace

Result<std::string> RunIsolated(const std::function<std::string()>& fn, int timeout_ms,
                                const std::string& what) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return MakeError(what + ": pipe: " + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]), ::close(fds[1]);
    return MakeError(what + ": fork: " + std::strerror(errno));
  }
  if (pid == 0) {
    ::close(fds[0]);
    // A crash ends the child by its signal, not in a sanitizer's or fuzzer's handler (which
    // would report the parent's input as a crash of ours).
    for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) ::signal(sig, SIG_DFL);
    WriteAll(fds[1], fn());
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  bool timed_out = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;  // timeout: the loop's check ends it
    char buf[4096];
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // EOF: the child wrote all and exited (or died)
    out.append(buf, static_cast<size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  char msg[96];
  if (timed_out) {
    std::snprintf(msg, sizeof msg, ": the parser did not finish within %.1f s", timeout_ms / 1e3);
    return MakeError(what + msg);
  }
  if (WIFSIGNALED(status)) {
    std::snprintf(msg, sizeof msg, ": the parser crashed (signal %d)", WTERMSIG(status));
    return MakeError(what + msg);
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::snprintf(msg, sizeof msg, ": the parser failed (exit %d)", WEXITSTATUS(status));
    return MakeError(what + msg);
  }
  return out;
}

}  // namespace mct
