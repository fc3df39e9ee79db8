// Test helpers for the capture sources (see capture_util.h).
#include "tests/support/capture_util.h"

#include <cassert>

namespace mct::capture::testing {

sim::Scene FastRig3Scene(uint64_t seed) {
  auto s = sim::MakePreset("rig3", seed);
  assert(s.ok());
  sim::Scene scene = std::move(s).value();
  scene.render.supersample = 1;
  return scene;
}

uint64_t HashPixels(const uint8_t* data, int width, int height, int stride) {
  uint64_t h = 1469598103934665603ull;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      h ^= data[y * stride + x];
      h *= 1099511628211ull;
    }
  return h;
}

RecordingConsumer::RecordingConsumer(CameraSource* source) : source_(source) {
  records_.reserve(4096);
  thread_ = std::thread([this] {
    while (!quit_.load()) {
      FrameHandle f = source_->frames().PopFor(20'000'000);
      if (!f) {
        // Frames pushed between the timeout and this check, before a stop: drain them first.
        if (!source_->frames().stopped()) continue;
        f = source_->frames().TryPop();
        if (!f) return;
      }
      Record r;
      r.meta = f.meta();
      r.first_pixel = f.data()[0];
      r.image_hash = HashPixels(f.data(), f.meta().width, f.meta().height, f.meta().stride);
      records_.push_back(r);
    }
  });
}

RecordingConsumer::~RecordingConsumer() {
  quit_.store(true);  // a failed test may never stop the source
  Finish();
}

void RecordingConsumer::Finish() {
  if (thread_.joinable()) thread_.join();
}

}  // namespace mct::capture::testing
