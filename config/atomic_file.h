// Crash-safe file writes: content goes to a temp file with a random name next to the target
// (created O_EXCL|O_NOFOLLOW), which is fsync'ed and renamed over the target, so readers see the
// old file or the new one, never half of one.
#pragma once

#include <string>

#include "core/base/result.h"

namespace mct {

Status WriteFileAtomic(const std::string& path, const std::string& content);
// A regular file of at most kMaxDataFileBytes (core/base/input_file.h).
Result<std::string> ReadFileToString(const std::string& path);

// Building blocks shared with the output-set writer (config/output_set.h).
std::string RandomSuffix();  // 16 hex digits from getrandom
// Creates PREFIX + RandomSuffix() with O_CREAT|O_EXCL|O_NOFOLLOW, mode 0644 (umask applies);
// returns the fd (or -1, errno set) and the name in *created.
int CreateExclusiveFile(const std::string& prefix, std::string* created);
Status FsyncDirectory(const std::string& dir);

}  // namespace mct
