// Text from outside (network messages, file contents, file names) made safe to print: a
// terminal must never receive its escape sequences or invalid UTF-8, and a log line stays one
// line. Valid printable UTF-8 passes unchanged.
#pragma once

#include <string>
#include <string_view>

namespace mct {

// Each byte of an invalid UTF-8 sequence, each C0/C1 control character (ESC, CR, LF, BEL, ...,
// U+0080..U+009F), DEL and each bidirectional override (U+202A..U+202E, U+2066..U+2069) becomes
// "\xNN" per byte; so does every byte in `also_escape` (e.g. "," for a CSV field).
std::string PrintableText(std::string_view text, std::string_view also_escape = {});

}  // namespace mct
