#include "config/install_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "config/atomic_file.h"
#include "core/base/input_file.h"

namespace mct {
namespace {

#define MCT_TRY(expr) \
  if (auto st_ = (expr); !st_.ok()) return st_

struct Split {
  std::string dir, name;
};
Split SplitPath(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return {".", path};
  return {slash == 0 ? "/" : path.substr(0, slash), path.substr(slash + 1)};
}

std::string TempPrefix(const std::string& path) {
  const Split s = SplitPath(path);
  return s.dir + "/." + s.name + ".install-";
}

Error Errno(const std::string& what, const std::string& path, int err) {
  return MakeError(what + " '" + path + "': " + std::strerror(err));
}

void Step(const InstallFileOptions& o, const char* step) {
  if (o.after_step) o.after_step(step);
}

// Regular file: true; absent: false (*exists = false); anything else is an error.
Status CheckTarget(const std::string& path, bool* exists, mode_t* mode) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno != ENOENT) return Errno("cannot stat", path, errno);
    *exists = false;
    return OkStatus();
  }
  if (S_ISLNK(st.st_mode))
    return MakeError("'" + path +
                     "' is a symbolic link: an install never writes through a link nor replaces "
                     "it; point the config at the file itself");
  if (!S_ISREG(st.st_mode)) return MakeError("'" + path + "' is not a regular file");
  *exists = true;
  *mode = st.st_mode & 07777;
  return OkStatus();
}

// Leftovers of a killed install: DIR/.NAME.install-<16 hex digits>, regular files only.
void RemoveStaleTemps(const std::string& path) {
  const Split s = SplitPath(path);
  const std::string prefix = "." + s.name + ".install-";
  DIR* d = ::opendir(s.dir.c_str());
  if (!d) return;
  while (const dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n.size() != prefix.size() + 16 || n.compare(0, prefix.size(), prefix) != 0) continue;
    if (n.find_first_not_of("0123456789abcdef", prefix.size()) != std::string::npos) continue;
    struct stat st {};
    const std::string full = s.dir + "/" + n;
    if (::lstat(full.c_str(), &st) == 0 && S_ISREG(st.st_mode)) ::unlink(full.c_str());
  }
  ::closedir(d);
}

// content -> a new temp file with `mode`, fsync'ed; its name in *tmp.
Status WriteTemp(const std::string& path, const std::string& content, mode_t mode,
                 std::string* tmp) {
  const int fd = CreateExclusiveFile(TempPrefix(path), tmp);
  if (fd < 0) return Errno("cannot create a temporary file next to", path, errno);
  auto fail = [&](const char* what) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp->c_str());
    return Errno(what, *tmp, err);
  };
  if (::fchmod(fd, mode) != 0) return fail("cannot set the mode of");
  for (size_t done = 0; done < content.size();) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail("cannot write");
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) return fail("cannot fsync");
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp->c_str());
    return Errno("cannot close", *tmp, err);
  }
  return OkStatus();
}

Status RenameInto(const std::string& tmp, const std::string& path) {
  if (::rename(tmp.c_str(), path.c_str()) == 0) return OkStatus();
  const int err = errno;
  ::unlink(tmp.c_str());
  return Errno("cannot rename a temporary file to", path, err);
}

// Writes content to `path` by temp file + rename (the last two steps of an install).
Status Replace(const std::string& path, const std::string& content, mode_t mode,
               const InstallFileOptions& o, const char* written, const char* renamed) {
  std::string tmp;
  MCT_TRY(WriteTemp(path, content, mode, &tmp));
  Step(o, written);
  MCT_TRY(RenameInto(tmp, path));
  Step(o, renamed);
  return OkStatus();
}

}  // namespace

std::string HealedCalibrationPath(const std::string& installed) {
  const std::string ext = ".yaml";
  if (installed.size() > ext.size() &&
      installed.compare(installed.size() - ext.size(), ext.size(), ext) == 0)
    return installed.substr(0, installed.size() - ext.size()) + ".healed.yaml";
  return installed + ".healed.yaml";
}

std::string PreviousPath(const std::string& path) { return path + ".prev"; }

Result<bool> CheckInstallTarget(const std::string& path) {
  bool exists = false, prev_exists = false;
  mode_t mode = 0;
  if (auto st = CheckTarget(path, &exists, &mode); !st.ok()) return st.error();
  if (auto st = CheckTarget(PreviousPath(path), &prev_exists, &mode); !st.ok()) return st.error();
  return exists;
}

Status InstallFile(const std::string& path, const std::string& content, const InstallFileOptions& o,
                   bool* had_previous) {
  bool exists = false, prev_exists = false;
  mode_t mode = 0644, prev_mode = 0;
  MCT_TRY(CheckTarget(path, &exists, &mode));
  const std::string prev = PreviousPath(path);
  MCT_TRY(CheckTarget(prev, &prev_exists, &prev_mode));
  RemoveStaleTemps(path);
  if (had_previous) *had_previous = exists;
  if (exists) {
    auto old = ReadInputFile(path, kMaxConfigFileBytes);
    if (!old.ok()) return old.error();
    MCT_TRY(Replace(prev, *old, mode, o, "previous written", "previous kept"));
  }
  MCT_TRY(Replace(path, content, mode, o, "new written", "new renamed"));
  MCT_TRY(FsyncDirectory(SplitPath(path).dir));
  Step(o, "directory synced");
  return OkStatus();
}

Status RollbackFile(const std::string& path, const InstallFileOptions& o) {
  bool exists = false, prev_exists = false;
  mode_t mode = 0644, prev_mode = 0644;
  MCT_TRY(CheckTarget(path, &exists, &mode));
  const std::string prev = PreviousPath(path);
  MCT_TRY(CheckTarget(prev, &prev_exists, &prev_mode));
  if (!prev_exists)
    return MakeError("no previous version to roll back to: '" + prev + "' is absent");
  RemoveStaleTemps(path);
  if (!exists) {  // nothing installed: the previous one becomes it (a copy stays as .prev)
    auto p = ReadInputFile(prev, kMaxConfigFileBytes);
    if (!p.ok()) return p.error();
    MCT_TRY(Replace(path, *p, prev_mode, o, "new written", "new renamed"));
  } else if (::renameat2(AT_FDCWD, prev.c_str(), AT_FDCWD, path.c_str(), RENAME_EXCHANGE) == 0) {
    Step(o, "exchanged");
  } else if (errno == EINVAL) {
    auto p = ReadInputFile(prev, kMaxConfigFileBytes);
    if (!p.ok()) return p.error();
    auto cur = ReadInputFile(path, kMaxConfigFileBytes);
    if (!cur.ok()) return cur.error();
    MCT_TRY(Replace(path, *p, mode, o, "new written", "new renamed"));
    MCT_TRY(Replace(prev, *cur, mode, o, "previous written", "previous kept"));
  } else {
    return Errno("cannot exchange '" + prev + "' and", path, errno);
  }
  MCT_TRY(FsyncDirectory(SplitPath(path).dir));
  Step(o, "directory synced");
  return OkStatus();
}

}  // namespace mct
