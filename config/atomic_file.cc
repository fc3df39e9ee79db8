// Crash-safe writes: write a temp file next to the target, fsync it, rename it over the target,
// then fsync the directory so the rename itself survives a power cut. Any failure removes the
// temp file. The temp file's name is random and it is created with O_EXCL|O_NOFOLLOW, so a file
// or symlink planted in the directory is never opened, let alone written through.
#include "config/atomic_file.h"

#include <fcntl.h>
#include <sys/random.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "core/base/input_file.h"

namespace mct {
namespace {

std::string DirName(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

Error WriteError(const std::string& path, const std::string& what, int err) {
  return MakeError("cannot write '" + path + "': " + what + ": " + std::strerror(err));
}

}  // namespace

std::string RandomSuffix() {
  uint64_t r = 0;
  if (::getrandom(&r, sizeof r, 0) != static_cast<ssize_t>(sizeof r))
    r = static_cast<uint64_t>(::getpid()) * 0x9E3779B97F4A7C15ULL ^
        static_cast<uint64_t>(reinterpret_cast<uintptr_t>(&r));
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(r));
  return buf;
}

int CreateExclusiveFile(const std::string& prefix, std::string* created) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    *created = prefix + RandomSuffix();
    const int fd =
        ::open(created->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd >= 0 || errno != EEXIST) return fd;
  }
  return -1;  // errno == EEXIST
}

Status FsyncDirectory(const std::string& dir) {
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return MakeError("cannot open directory '" + dir + "': " + std::strerror(errno));
  const int rc = ::fsync(dfd);
  const int err = errno;
  ::close(dfd);
  if (rc != 0) return MakeError("cannot fsync directory '" + dir + "': " + std::strerror(err));
  return OkStatus();
}

Status WriteFileAtomic(const std::string& path, const std::string& content) {
  if (path.empty()) return MakeError("cannot write '': empty path");
  std::string tmp;
  const int fd = CreateExclusiveFile(path + ".tmp-", &tmp);
  if (fd < 0) return WriteError(path, "cannot create a temporary file next to it", errno);
  auto fail = [&](const std::string& what) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    return WriteError(path, what, err);
  };
  const char* p = content.data();
  size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail("write failed");
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) return fail("fsync failed");
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return WriteError(path, "close failed", err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return WriteError(path, "rename failed", err);
  }
  // Best effort: persist the directory entry; the data is already complete either way.
  (void)FsyncDirectory(DirName(path));
  return OkStatus();
}

Result<std::string> ReadFileToString(const std::string& path) {
  return ReadInputFile(path, kMaxDataFileBytes);
}

}  // namespace mct
