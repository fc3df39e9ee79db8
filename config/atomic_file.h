// Crash-safe file writes: content goes to "<path>.tmp.<pid>" which is fsync'ed and renamed over
// the target, so readers see the old file or the new one, never half of one.
#pragma once

#include <string>

#include "core/base/result.h"

namespace mct {

Status WriteFileAtomic(const std::string& path, const std::string& content);
Result<std::string> ReadFileToString(const std::string& path);

}  // namespace mct
