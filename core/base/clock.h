// The host's monotonic clock (CLOCK_MONOTONIC, ns): every local stamp of capture, detection,
// tracking and publishing uses it, so stamps taken on different threads compare directly.
#pragma once

#include <cstdint>

namespace mct {

int64_t MonotonicNowNs();
void SleepUntilMonotonicNs(int64_t t_ns);  // absolute CLOCK_MONOTONIC deadline, EINTR-safe

}  // namespace mct
