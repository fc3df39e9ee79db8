// Installing a file that a running service reads (the calibration a mctrackd config names), so
// that a kill or a power cut at any moment leaves NAME holding the old content or the new one,
// whole, and the previous content kept as NAME.prev:
//  1. NAME must be a regular file or absent. A symbolic link is refused, never written through
//     and never replaced (where it points is the administrator's choice; point the config at the
//     real file).
//  2. The old content is copied into a new temp file (same mode), fsync'ed, renamed to NAME.prev.
//  3. The new content goes to a temp file (the old file's mode, 0644 for a first install, umask
//     not applied: the service's user must read it), fsync'ed, renamed over NAME.
//  4. The directory is fsync'ed.
// Temp files are DIR/.NAME.install-<16 hex>, created O_EXCL|O_NOFOLLOW; ones a killed install
// left behind are removed by the next install or rollback.
// A kill between 2 and 3 leaves NAME old and NAME.prev old too (the one before is lost).
#pragma once

#include <functional>
#include <string>

#include "core/base/result.h"

namespace mct {

struct InstallFileOptions {
  // Called after each step with its name (tests: a pause there for a kill to land on).
  std::function<void(const char* step)> after_step;
};

std::string PreviousPath(const std::string& path);  // NAME.prev

// tracker.auto_heal's file next to the installed calibration (daemon/camera_healer.h, installed
// by `mctrack install-healed`): calibration.yaml -> calibration.healed.yaml, any other name
// NAME.healed.yaml.
std::string HealedCalibrationPath(const std::string& installed);
// Its header's line naming the calibration id it was healed from (the installed one then):
// "# healed_from_calibration: ID". The heal records follow as lines "#   ...".
inline constexpr char kHealedFromLine[] = "# healed_from_calibration: ";
inline constexpr char kHealRecordLine[] = "#   ";

// Step 1 alone, to refuse a link or a non-regular file before a long job; true if it exists.
Result<bool> CheckInstallTarget(const std::string& path);

// *had_previous: NAME existed (and is now NAME.prev).
Status InstallFile(const std::string& path, const std::string& content,
                   const InstallFileOptions& options = {}, bool* had_previous = nullptr);

// NAME and NAME.prev exchanged in one step (renameat2 RENAME_EXCHANGE): NAME is the previous
// content again, NAME.prev the one it replaced, so a second rollback undoes the first. Both must
// be regular files. Where the filesystem cannot exchange (EINVAL), NAME.prev is installed over
// NAME as in InstallFile and the replaced content becomes NAME.prev after it.
Status RollbackFile(const std::string& path, const InstallFileOptions& options = {});

}  // namespace mct
