// mct_charuco_session DIR FOLDER VIEWS [pinhole-radtan|fisheye] [SEED]: writes a simulated
// ChArUco calibration session DIR/FOLDER/<n>.png (tests/support/charuco_synth.h, the default
// board charuco:5x7:0.04:0.03:DICT_4X4_50) for tests/cli/intrinsics.sh, and prints the true
// intrinsics "fx fy cx cy".
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "tests/support/charuco_synth.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s DIR FOLDER VIEWS [pinhole-radtan|fisheye] [SEED]\n", argv[0]);
    return 2;
  }
  try {
    const std::string model = argc > 4 ? argv[4] : "pinhole-radtan";
    mct::test::CharucoSynthOptions o;
    o.camera =
        mct::test::CharucoTestCamera(model == "fisheye" ? mct::CameraModel::kFisheyeEquidistant
                                                        : mct::CameraModel::kPinholeRadTan);
    if (model == "fisheye") {  // f 420 px: closer for the same board size in the image
      o.min_distance = 0.22;
      o.max_distance = 0.34;
    }
    o.views = std::atoi(argv[3]);
    if (argc > 5) o.seed = static_cast<uint32_t>(std::atoi(argv[5]));
    mct::test::WriteCharucoSession(argv[1], std::atoi(argv[2]), mct::test::RenderCharucoViews(o));
    std::printf("%.6f %.6f %.6f %.6f\n", o.camera.fx(), o.camera.fy(), o.camera.cx(),
                o.camera.cy());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mct_charuco_session: %s\n", e.what());
    return 1;
  }
  return 0;
}
