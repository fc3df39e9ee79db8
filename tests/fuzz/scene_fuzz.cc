// Fuzzes the simulator's scene YAML reader (ReadScene, capture/sim/scene_io.cc).
#include "capture/sim/scene.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = mct::fuzz::WriteTemp("scene.yaml", mct::fuzz::Bytes(data, size));
  (void)mct::sim::ReadScene(path);
  return 0;
}
