// Fuzzes the detections JSON Lines reader (config/detections_read.cc), whose frame lines go
// through the hand-written fast path first (config/detections_fast.cc) and the JSON parser after.
#include "config/detections_io.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mct::DetectionsReadSummary summary;
  (void)mct::ParseDetections("fuzz.jsonl", mct::fuzz::Bytes(data, size), &summary);
  return 0;
}
