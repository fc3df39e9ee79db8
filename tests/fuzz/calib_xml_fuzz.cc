// Fuzzes layout A's calib.xml reader (ReadCalibXml: OpenCV FileStorage, then our checks).
#include "config/image_folder.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = mct::fuzz::WriteTemp("calib.xml", mct::fuzz::Bytes(data, size));
  (void)mct::ReadCalibXml(path, "cam0");
  return 0;
}
