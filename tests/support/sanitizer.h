// Whether this test runs in a CI sanitizer stage (MCT_SANITIZER set by tools/run-tests, code
// several times slower): tests that assert real-time figures (speed, latency, rates) relax them
// there by an explicit factor; a normal run keeps its limits.
#pragma once

#include <cstdlib>

namespace mct::testing {

inline bool UnderSanitizer() {
  const char* v = std::getenv("MCT_SANITIZER");
  return v != nullptr && *v != '\0';
}

// Multiplies a time limit: 1 normally, 20 under a sanitizer (TSan is ~5-15x slower, ASan ~2-3x,
// on a shared machine).
inline double SanitizerTimeScale() { return UnderSanitizer() ? 20.0 : 1.0; }

}  // namespace mct::testing
