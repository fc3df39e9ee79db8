// A driver's 32-bit frame sequence -> the per-run FrameMetadata::sequence (0 at the first frame,
// gaps kept), with the frames lost in each gap. Unsigned differences survive the 32-bit wrap; a
// repeated or backwards number (a step of 0 or >= 2^31) counts as one step and is reported.
// Shared by the V4L2 and libcamera backends (libcamera's sequence is the V4L2 one).
#pragma once

#include <cstdint>

namespace mct::capture {

struct FrameSequence {
  struct Step {
    uint64_t sequence = 0;  // relative to the first frame
    uint32_t lost = 0;      // frames skipped before this one
    bool regression = false;
  };
  void Reset() { have_first = false; }
  Step Next(uint32_t driver_sequence) {
    Step s;
    if (!have_first) {
      have_first = true;
      relative = 0;
    } else {
      const uint32_t step = driver_sequence - last;
      if (step == 0 || step >= 0x8000'0000u) {
        s.regression = true;
        relative += 1;
      } else {
        s.lost = step - 1;
        relative += step;
      }
    }
    last = driver_sequence;
    s.sequence = relative;
    return s;
  }
  bool have_first = false;
  uint32_t last = 0;
  uint64_t relative = 0;
};

}  // namespace mct::capture
