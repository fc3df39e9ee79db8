// Fuzzes layout A's timestamps.csv parser (ParseTimestampsCsv).
#include "config/image_folder.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)mct::ParseTimestampsCsv("timestamps.csv", mct::fuzz::Bytes(data, size));
  return 0;
}
