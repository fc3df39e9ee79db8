// Test helper: publishes the sample pose, detections and status messages (sample_messages.h)
// on their default channels, COUNT rounds PERIOD_MS apart, then exits.
// Usage: lcm_publish_sample [URL [COUNT [PERIOD_MS]]]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "lcmtypes/channels.h"
#include "tests/lcm/sample_messages.h"

int main(int argc, char** argv) {
  const std::string url = argc > 1 ? argv[1] : std::string(mct::lcm_channels::kDefaultUrl);
  const int count = argc > 2 ? std::atoi(argv[2]) : 20;
  const int period_ms = argc > 3 ? std::atoi(argv[3]) : 50;
  if (count < 1 || count > 10000 || period_ms < 0 || period_ms > 10000) {
    std::fprintf(stderr, "lcm_publish_sample: bad COUNT or PERIOD_MS\n");
    return 2;
  }
  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "lcm_publish_sample: cannot open LCM url '%s'\n", url.c_str());
    return 1;
  }
  const auto pose = mct::lcm_test::SamplePose();
  const auto detections = mct::lcm_test::SampleDetections();
  const auto status = mct::lcm_test::SampleStatus();
  for (int i = 0; i < count; ++i) {
    if (lcm.publish(mct::lcm_channels::Pose(pose.object_id), &pose) != 0 ||
        lcm.publish(mct::lcm_channels::Detections(detections.camera_id), &detections) != 0 ||
        lcm.publish(std::string(mct::lcm_channels::kStatus), &status) != 0) {
      std::fprintf(stderr, "lcm_publish_sample: publish failed\n");
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(period_ms));
  }
  return 0;
}
