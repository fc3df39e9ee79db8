// Test helpers for the capture sources: a fast-rendering simulated rig, per-camera consumer
// threads that record frame metadata, and a layout-A folder writer.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "capture/sim/scene.h"
#include "capture/source/camera_source.h"

namespace mct::capture::testing {

// Preset "rig3" (3 x 640x480) with supersample 1 so that preloading stays cheap in tests.
sim::Scene FastRig3Scene(uint64_t seed = 5);

// Pops frames of one source on its own thread until its pool is stopped (source stopped, in
// error, or end of replay) and drained; records every frame's metadata, first pixel and hash.
class RecordingConsumer {
 public:
  explicit RecordingConsumer(CameraSource* source);
  ~RecordingConsumer();
  void Finish();  // waits for the stopped-and-drained pool; the destructor also gives up
  struct Record {
    FrameMetadata meta;
    uint8_t first_pixel = 0;
    uint64_t image_hash = 0;  // FNV-1a of the pixels
  };
  const std::vector<Record>& records() const { return records_; }  // after Finish()

 private:
  CameraSource* source_;
  std::atomic<bool> quit_{false};
  std::vector<Record> records_;
  std::thread thread_;
};

uint64_t HashPixels(const uint8_t* data, int width, int height, int stride);

}  // namespace mct::capture::testing
