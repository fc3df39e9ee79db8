// Reading user-supplied input files safely: only regular files are read (a directory, FIFO,
// socket or device is refused with a clear error instead of crashing or blocking), and never
// more than a size limit, so /dev/zero or a runaway file cannot exhaust memory.
#pragma once

#include <cstddef>
#include <string>

#include "core/base/result.h"

namespace mct {

inline constexpr size_t kMaxConfigFileBytes = size_t{16} << 20;  // YAML / XML / CSV settings
inline constexpr size_t kMaxDataFileBytes = size_t{1} << 30;     // detections, trajectories, images

// Ok if `path` names a regular file (symlinks followed) of at most `max_bytes`; otherwise an
// Error "'PATH': is a directory, not a file" / "...: larger than N MiB" etc. For readers that
// must hand the path to a library (OpenCV, yaml-cpp) rather than read the bytes themselves.
Status CheckInputFile(const std::string& path, size_t max_bytes);

// The whole content of a regular file of at most `max_bytes`. Opened non-blocking, so a FIFO
// never blocks the caller: it is refused after fstat.
Result<std::string> ReadInputFile(const std::string& path, size_t max_bytes);

}  // namespace mct
