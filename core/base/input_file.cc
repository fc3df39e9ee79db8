// Regular-file-only, size-limited input reading (see input_file.h).
#include "core/base/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace mct {
namespace {

const char* KindName(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  return "not a regular file";
}

std::string MiB(size_t bytes) { return std::to_string(bytes >> 20) + " MiB"; }

Status CheckStat(const std::string& path, const struct stat& st, size_t max_bytes) {
  if (!S_ISREG(st.st_mode))
    return MakeError("'" + path + "': is " + KindName(st.st_mode) + ", not a regular file");
  if (static_cast<unsigned long long>(st.st_size) > max_bytes)
    return MakeError("'" + path + "': larger than the " + MiB(max_bytes) + " limit for this input");
  return OkStatus();
}

}  // namespace

Status CheckInputFile(const std::string& path, size_t max_bytes) {
  struct stat st {};
  if (path.empty()) return MakeError("empty file name");
  if (::stat(path.c_str(), &st) != 0)
    return MakeError("cannot open '" + path + "': " + std::strerror(errno));
  return CheckStat(path, st, max_bytes);
}

Result<std::string> ReadInputFile(const std::string& path, size_t max_bytes) {
  if (path.empty()) return MakeError("empty file name");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) return MakeError("cannot open '" + path + "': " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    return MakeError("cannot stat '" + path + "': " + std::strerror(err));
  }
  if (Status s = CheckStat(path, st, max_bytes); !s.ok()) {
    ::close(fd);
    return s.error();
  }
  std::string out;
  out.resize(static_cast<size_t>(st.st_size));
  size_t used = 0;
  for (;;) {
    if (used == out.size()) {
      if (out.size() > max_bytes) break;  // grew past the limit while being read
      out.resize(out.size() < 4096 ? 4096 : out.size() * 2);
    }
    const ssize_t n = ::read(fd, out.data() + used, out.size() - used);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return MakeError("cannot read '" + path + "': " + std::strerror(err));
    }
    if (n == 0) break;
    used += static_cast<size_t>(n);
  }
  ::close(fd);
  if (used > max_bytes)
    return MakeError("'" + path + "': larger than the " + MiB(max_bytes) + " limit for this input");
  out.resize(used);
  return out;
}

}  // namespace mct
