// Fuzzes the calibration.yaml reader and its physical checks (ReadCalibration).
#include "config/calibration_io.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = mct::fuzz::WriteTemp("calibration.yaml", mct::fuzz::Bytes(data, size));
  (void)mct::ReadCalibration(path);
  return 0;
}
