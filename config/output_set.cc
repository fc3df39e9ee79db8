// Output sets written whole (see output_set.h): staging directory + one rename / exchange.
#include "config/output_set.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "config/atomic_file.h"

namespace mct {
namespace fs = std::filesystem;
namespace {

std::string Errno(int err) { return std::strerror(err); }

Error ExistsError(const std::string& path, const char* what) {
  return MakeError("'" + path + "' already exists (" + what + "); pass " + kOverwriteFlag +
                   " to replace it (the previous one is kept as '" + BackupPath(path) + "')");
}

// Staging directories of runs that were killed: ".<name>.partial-<pid>-..." whose pid is gone.
void RemoveStaleStaging(const fs::path& parent, const std::string& name) {
  const std::string prefix = "." + name + ".partial-";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(parent, ec)) {
    const std::string entry = e.path().filename().string();
    if (entry.rfind(prefix, 0) != 0) continue;
    const long pid = std::strtol(entry.c_str() + prefix.size(), nullptr, 10);
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)
      fs::remove_all(e.path(), ec);
  }
}

Status FsyncPath(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) return MakeError("cannot open '" + path + "': " + Errno(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return MakeError("fsync of '" + path + "' failed: " + Errno(err));
  return OkStatus();
}

// fsync of every regular file and directory below `root` (syncfs would flush the whole file
// system, other programs' data included).
Status FsyncTree(const std::string& root) {
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    const auto type = it->symlink_status(ec).type();
    if (type == fs::file_type::regular) {
      if (auto s = FsyncPath(it->path().string(), 0); !s.ok()) return s;
    } else if (type == fs::file_type::directory) {
      if (auto s = FsyncPath(it->path().string(), O_DIRECTORY); !s.ok()) return s;
    }
  }
  if (ec) return MakeError("cannot list '" + root + "': " + ec.message());
  return FsyncPath(root, O_DIRECTORY);
}

bool IsEmptyDirectory(const fs::path& p) {
  std::error_code ec;
  return fs::is_empty(p, ec) && !ec;
}

}  // namespace

std::string BackupPath(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return p + ".prev";
}

Result<std::unique_ptr<OutputSet>> OutputSet::Begin(const std::string& dir, bool overwrite) {
  if (dir.empty()) return MakeError("empty output directory name");
  fs::path target = fs::path(dir).lexically_normal();
  if (target.filename().empty()) target = target.parent_path();  // "out/" -> "out"
  if (target.filename().empty() || target.filename() == "." || target.filename() == "..")
    return MakeError("'" + dir + "': name a directory to create, not '.' or '..'");
  struct stat st {};
  if (::lstat(target.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode) && !(S_ISLNK(st.st_mode) && fs::is_directory(target)))
      return MakeError("'" + dir + "' exists and is not a directory");
    if (!overwrite && !IsEmptyDirectory(target)) return ExistsError(dir, "a non-empty directory");
  } else if (errno != ENOENT) {
    return MakeError("cannot access '" + dir + "': " + Errno(errno));
  }
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) return MakeError("cannot create '" + parent.string() + "': " + ec.message());
  const std::string name = target.filename().string();
  RemoveStaleStaging(parent, name);
  std::unique_ptr<OutputSet> set(new OutputSet());
  set->dir_ = target.string();
  set->overwrite_ = overwrite;
  for (int attempt = 0; attempt < 100 && set->staging_.empty(); ++attempt) {
    const std::string cand =
        (parent / ("." + name + ".partial-" + std::to_string(::getpid()) + "-" + RandomSuffix()))
            .string();
    if (::mkdir(cand.c_str(), 0755) == 0)
      set->staging_ = cand;  // mkdir never follows a link
    else if (errno != EEXIST)
      return MakeError("cannot create a staging directory in '" + parent.string() +
                       "': " + Errno(errno));
  }
  if (set->staging_.empty())
    return MakeError("cannot create a staging directory for '" + dir + "'");
  return set;
}

OutputSet::~OutputSet() {
  if (committed_ || staging_.empty()) return;
  std::error_code ec;
  fs::remove_all(staging_, ec);
}

std::string OutputSet::File(const std::string& relative) const {
  return (fs::path(staging_) / relative).string();
}

std::string OutputSet::Explain(const Error& error) const {
  std::string m = error.message;
  for (size_t at; (at = m.find(staging_)) != std::string::npos;)
    m.replace(at, staging_.size(), dir_);
  return committed_ ? m : m + " ('" + dir_ + "' is unchanged)";
}

Status OutputSet::Commit() {
  if (committed_) return MakeError("output set '" + dir_ + "' committed twice");
  // Everything written (images too, not only the fsync'ed atomic files) must be on disk before
  // the rename that publishes it.
  if (auto s = FsyncTree(staging_); !s.ok())
    return MakeError("cannot write '" + dir_ + "': " + s.error().message);
  const std::string parent =
      fs::path(dir_).has_parent_path() ? fs::path(dir_).parent_path().string() : std::string(".");
  struct stat st {};
  const bool exists = ::lstat(dir_.c_str(), &st) == 0;
  if (!exists || IsEmptyDirectory(dir_)) {
    // Absent, or an empty directory (nothing to lose): rename replaces it atomically.
    if (::rename(staging_.c_str(), dir_.c_str()) != 0) {
      const int err = errno;
      if (err == ENOTEMPTY || err == EEXIST) return ExistsError(dir_, "created meanwhile");
      return MakeError("cannot move the new set into '" + dir_ + "': " + Errno(err));
    }
  } else {
    if (!overwrite_) return ExistsError(dir_, "created meanwhile");
    backup_ = BackupPath(dir_);
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, dir_.c_str(), RENAME_EXCHANGE) != 0) {
      const int err = errno;
      if (err != EINVAL && err != ENOSYS)
        return MakeError("cannot swap the new set into '" + dir_ + "': " + Errno(err));
      // No exchange on this file system: DIR is briefly absent (never mixed).
      DiscardBackup();
      if (::rename(dir_.c_str(), backup_.c_str()) != 0 ||
          ::rename(staging_.c_str(), dir_.c_str()) != 0)
        return MakeError("cannot move the new set into '" + dir_ + "': " + Errno(errno));
      committed_ = true;
      (void)FsyncDirectory(parent);
      return OkStatus();
    }
    committed_ = true;  // DIR is the new set; staging_ now holds the old one
    if (!DiscardBackup() || ::rename(staging_.c_str(), backup_.c_str()) != 0)
      return MakeError("new set written to '" + dir_ +
                       "', but the previous one could not be kept as '" + backup_ +
                       "' (it is in '" + staging_ + "')");
  }
  committed_ = true;
  (void)FsyncDirectory(parent);
  return OkStatus();
}

// An older DIR.prev is first renamed to a staging name (atomic), then deleted: a kill during the
// deletion leaves a half-deleted directory under a name the next run cleans up, never a
// half-deleted DIR.prev.
bool OutputSet::DiscardBackup() {
  struct stat st {};
  if (::lstat(backup_.c_str(), &st) != 0) return errno == ENOENT;
  const std::string trash = staging_ + "-old";
  if (::rename(backup_.c_str(), trash.c_str()) != 0) return false;
  std::error_code ec;
  fs::remove_all(trash, ec);
  return true;
}

Status CheckOutputFile(const std::string& path, bool overwrite) {
  if (path.empty()) return MakeError("empty output file name");
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return OkStatus();
    return MakeError("cannot access '" + path + "': " + Errno(errno));
  }
  if (S_ISDIR(st.st_mode)) return MakeError("'" + path + "' is a directory, not a file");
  if (!overwrite) return ExistsError(path, "a file");
  return OkStatus();
}

Status KeepBackup(const std::string& path, std::string* backup) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return OkStatus();  // nothing to keep
  const std::string prev = BackupPath(path);
  if (::unlink(prev.c_str()) != 0 && errno != ENOENT)
    return MakeError("cannot replace the backup '" + prev + "': " + Errno(errno));
  if (::link(path.c_str(), prev.c_str()) != 0)
    return MakeError("cannot keep '" + path + "' as '" + prev + "': " + Errno(errno));
  if (backup) *backup = prev;
  return OkStatus();
}

}  // namespace mct
