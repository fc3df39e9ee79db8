// Runs a parser of hostile input in a forked child process with a time limit, for parsers that
// can crash or never return (OpenCV 4.6's FileStorage: found by fuzz_calib_xml). The child
// calls fn, writes its string to a pipe and _exits; the parent gets that string, or an error.
#pragma once

#include <functional>
#include <string>

#include "core/base/result.h"

namespace mct {

// Errors (after `what`): "the parser crashed (signal 11)", "the parser did not finish within
// 2.0 s", or a fork / pipe failure. fn must not throw (catch inside it).
Result<std::string> RunIsolated(const std::function<std::string()>& fn, int timeout_ms,
                                const std::string& what);

}  // namespace mct
