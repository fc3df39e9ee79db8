// Fuzzes the mctrackd config reader (ReadDaemonConfig). A valid calibration.yaml sits beside the
// config, so inputs naming it (as the seeds do) get past the calibration to the cross-checks.
#include "config/calibration_io.h"
#include "daemon/daemon_config.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool calibration_copied = [] {
    std::filesystem::copy_file(MCT_FUZZ_CALIBRATION, mct::fuzz::TempDir() + "/calibration.yaml",
                               std::filesystem::copy_options::overwrite_existing);
    return true;
  }();
  (void)calibration_copied;
  const std::string path = mct::fuzz::WriteTemp("mctrackd.yaml", mct::fuzz::Bytes(data, size));
  (void)mct::ReadDaemonConfig(path);
  return 0;
}
