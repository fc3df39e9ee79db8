#include "tools/service_client.h"

#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "capture/record/session_transfer.h"
#include "config/output_set.h"
#include "daemon/daemon_config.h"
#include "tools/common.h"
#include "tools/service_yield.h"

namespace fs = std::filesystem;

namespace mct::tools {
namespace {

std::atomic<int> g_interrupt{0};
void OnInterrupt(int sig) { g_interrupt.store(sig); }

struct Fd {
  int fd;
  ~Fd() { ::close(fd); }
};

// The next line from the service; while waiting, a Ctrl-C is passed on as "stop" (once), so
// that the service ends the recording cleanly and still sends the session.
Result<std::string> NextLine(capture::LineReader& in, int fd, bool* stop_sent) {
  for (;;) {
    auto line = in.ReadLine(200);
    if (line.ok()) return line;
    if (line.error().message.rfind("no answer", 0) != 0) return line.error();
    if (g_interrupt.load() != 0 && !*stop_sent) {
      *stop_sent = true;
      std::fprintf(stderr, "record: stopping (the service finishes the session)\n");
      if (!capture::SendAll(fd, "stop\n")) return MakeError("the service closed the connection");
    }
  }
}

}  // namespace

Result<int> ConnectService(const std::string& socket, bool* absent) {
  *absent = false;
  sockaddr_un addr{};
  if (socket.empty() || socket.size() >= sizeof(addr.sun_path)) {
    *absent = true;
    return MakeError("no control socket path");
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(std::string("socket: ") + std::strerror(errno));
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, socket.c_str(), sizeof(addr.sun_path) - 1);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int e = errno;
    ::close(fd);
    *absent = e == ENOENT || e == ECONNREFUSED || e == ENOTDIR;
    std::string why = socket + ": " + std::strerror(e);
    if (e == EACCES)
      why +=
          " (the socket is mctrackd's and only its group may use it: sudo usermod -aG mctrack "
          "$USER, then log in again)";
    return MakeError(why);
  }
  return fd;
}

void YieldToRunningService(const std::string& config) {
  auto o = ReadDaemonConfig(config);
  const std::string socket = ClientControlSocket(o.ok() ? o->control : DaemonControlOptions{});
  bool absent = false;
  auto fd = ConnectService(socket, &absent);
  if (!fd.ok()) return;  // no service, or not ours to ask: nothing to yield to
  ::close(*fd);
  auto nice = LowerPriority();
  if (nice.ok()) {
    std::printf(
        "mctrackd is running (%s answers): recalibrating at nice %d so that its threads come "
        "first (--geometry-threads N uses at most N cores)\n",
        socket.c_str(), *nice);
    std::fflush(stdout);  // before the minutes of work it is about
  } else {
    std::fprintf(stderr,
                 "warning: mctrackd is running, but recalibrate's priority is not lowered: %s\n",
                 nice.error().message.c_str());
  }
}

int RecordThroughService(int fd_in, const ServiceRecordArgs& a) {
  Fd fd{fd_in};
  auto out = OutputSet::Begin(a.out, a.overwrite);  // an existing SESSION refused before asking
  if (!out.ok()) return Fail("record", out.error().message);
  char req[200];
  std::snprintf(req, sizeof(req),
                "record duration_s=%.17g until_covered=%d min_pair_observations=%d\n", a.duration_s,
                a.until_covered ? 1 : 0, a.min_pair_observations);
  if (!capture::SendAll(fd.fd, req)) return Fail("record", "the service closed the connection");
  struct sigaction sa {};
  sa.sa_handler = OnInterrupt;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  capture::LineReader in(fd.fd);
  bool stop_sent = false, fault = false;
  int64_t files = 0;
  for (;;) {
    auto line = NextLine(in, fd.fd, &stop_sent);
    if (!line.ok()) return Fail("record", "mctrackd: " + line.error().message);
    const std::string& l = *line;
    if (l.rfind("error: ", 0) == 0) return Fail("record", "mctrackd: " + l.substr(7));
    if (l.rfind("progress: ", 0) == 0 || l.rfind("info: ", 0) == 0) {
      std::fprintf(stderr, "record: %s\n", l.substr(l.find(' ') + 1).c_str());
    } else if (l.rfind("fault: ", 0) == 0) {
      fault = true;
    } else if (l.rfind("file ", 0) == 0 || l.rfind("end ", 0) == 0) {
      if (Status st = capture::ReceiveFolder(in, l, (*out)->staging(), {}, &files); !st.ok())
        return Fail("record", "receiving the session: " + st.error().message);
      break;
    } else if (l.rfind("stopped: ", 0) == 0) {
      std::printf("%s\n", l.c_str());  // as standalone: "stopped: REASON"
    } else {                           // coverage, summary: the lines standalone prints
      std::printf("%s\n", l.substr(l.find(' ') + 1).c_str());
    }
  }
  if (Status st = (*out)->Commit(); !st.ok()) return Fail("record", st.error().message);
  // Only now may the service delete its copy.
  if (!capture::SendAll(fd.fd, "received\n") || !in.ReadLine(10'000).ok())
    std::fprintf(stderr,
                 "record: mctrackd did not confirm; its copy may remain in its state "
                 "directory (sessions/)\n");
  std::printf("%lld files -> %s\n", static_cast<long long>(files), a.out.c_str());
  if (fault)
    return Fail("record", "stopped by a fault (above); " + a.out +
                              " holds the frame sets recorded before it");
  return 0;
}

int SnapshotThroughService(int fd_in, const std::string& camera, const std::string& out,
                           bool overwrite) {
  Fd fd{fd_in};
  if (Status st = CheckOutputFile(out, overwrite); !st.ok())
    return Fail("snapshot", st.error().message);
  if (!capture::SendAll(fd.fd, "snapshot camera=" + camera + "\n"))
    return Fail("snapshot", "the service closed the connection");
  capture::LineReader in(fd.fd);
  const fs::path target(out);
  const fs::path tmp = target.parent_path().empty()
                           ? fs::path(".mct-snapshot-" + std::to_string(::getpid()))
                           : target.parent_path() / (".mct-snapshot-" + std::to_string(::getpid()));
  std::error_code ec;
  for (;;) {
    auto line = in.ReadLine(10'000);
    if (!line.ok()) return Fail("snapshot", "mctrackd: " + line.error().message);
    if (line->rfind("error: ", 0) == 0) return Fail("snapshot", "mctrackd: " + line->substr(7));
    if (line->rfind("focus: ", 0) == 0) {
      std::printf("%s\n", line->substr(7).c_str());
      continue;
    }
    fs::create_directory(tmp, ec);
    if (ec) return Fail("snapshot", tmp.string() + ": " + ec.message());
    Status st = capture::ReceiveFolder(in, *line, tmp.string(), {});
    if (st.ok() && !fs::exists(tmp / "snapshot.png")) st = MakeError("no snapshot.png received");
    if (st.ok()) st = KeepBackup(out);
    if (st.ok()) {
      fs::rename(tmp / "snapshot.png", target, ec);
      if (ec) st = MakeError(out + ": " + ec.message());
    }
    fs::remove_all(tmp, ec);
    if (!st.ok()) return Fail("snapshot", st.error().message);
    std::printf("-> %s\n", out.c_str());
    return 0;
  }
}

}  // namespace mct::tools
