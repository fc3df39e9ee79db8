// Fuzzes the caliscope importer's readers (tools/caliscope_io.h): every input goes to the
// camera_array.toml, charuco.toml and timestamps.csv parsers (the seeds are one of each).
#include "tests/fuzz/fuzz_util.h"
#include "tools/caliscope_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text = mct::fuzz::Bytes(data, size);
  (void)mct::tools::ParseCameraArray("camera_array.toml", text);
  (void)mct::tools::ParseCharucoBoard("charuco.toml", text);
  (void)mct::tools::ParseSyncCsv("timestamps.csv", text);
  return 0;
}
