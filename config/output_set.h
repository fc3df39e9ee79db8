// Output sets: every file a command writes under --out DIR is written into a fresh staging
// directory next to DIR and swapped in by one rename, so DIR is always wholly the old set or
// wholly the new one (kill -9, a full disk or a late error leave the old set untouched).
// An existing set is replaced only with overwrite (--overwrite); the old one is kept as DIR.prev.
#pragma once

#include <memory>
#include <string>

#include "core/base/result.h"

namespace mct {

// The one flag name every command uses to allow replacing an existing output.
inline constexpr const char* kOverwriteFlag = "--overwrite";
inline constexpr const char* kOverwriteHelp =
    "Replace an existing output (the previous one is kept as OUT.prev, an older .prev deleted)";

class OutputSet {
 public:
  // Checks DIR (an existing non-empty directory needs `overwrite`; a file there is an error),
  // creates DIR's parent if needed, removes staging directories left by killed runs, and creates
  // the staging directory "<parent>/.<name>.partial-<pid>-<random>" (mode 0755, O_EXCL-like).
  static Result<std::unique_ptr<OutputSet>> Begin(const std::string& dir, bool overwrite);
  ~OutputSet();  // not committed: the staging directory and everything in it are removed
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  const std::string& staging() const { return staging_; }  // write everything here
  std::string File(const std::string& relative) const;     // staging()/relative
  const std::string& backup() const { return backup_; }    // DIR.prev if one was made
  const std::string& dir() const { return dir_; }
  // A writer's error about a staging file, told with DIR's name (and that DIR is unchanged).
  std::string Explain(const Error& error) const;

  // Flushes the staging tree to disk (syncfs), then puts it at DIR: a plain rename when DIR is
  // absent or empty, an atomic exchange (renameat2 RENAME_EXCHANGE) with the old set otherwise,
  // after which the old set becomes DIR.prev (an older DIR.prev is deleted).
  Status Commit();

 private:
  OutputSet() = default;
  bool DiscardBackup();
  std::string dir_, staging_, backup_;
  bool overwrite_ = false;
  bool committed_ = false;
};

// For commands whose --out is a single file. CheckOutputFile, before the work: Ok when PATH does
// not exist or overwrite is set; an Error naming PATH and --overwrite otherwise (and for a
// directory). KeepBackup, just before the atomic replace: hard-links the current PATH (if any)
// as PATH.prev, replacing an older backup; *backup = PATH.prev when one was made.
Status CheckOutputFile(const std::string& path, bool overwrite);
Status KeepBackup(const std::string& path, std::string* backup = nullptr);

// "PATH.prev": where the previous version of an output is kept with --overwrite.
std::string BackupPath(const std::string& path);

}  // namespace mct
