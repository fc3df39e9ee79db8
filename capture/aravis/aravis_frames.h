// Per-frame bookkeeping of the Aravis backend that needs no camera: frame-id gaps (GVSP 1.x ids
// are 16 bit and skip 0 on wrap), the camera-to-host clock offset estimate, and the conversion
// of the camera's pixel formats to the pipeline's 8-bit grey.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace mct::capture {

// Counts frames missing between consecutive frame ids. GVSP 1.x ids run 1..65535 and wrap to 1
// (0 is invalid); ids above 65535 are GVSP 2.0 extended 64-bit ids, counted without wrap.
class FrameIdTracker {
 public:
  // Returns the number of frames lost since the previous id (0 for the first frame, a repeated
  // or an older id: a reset camera restarts its count and loses nothing we could see).
  uint64_t Next(uint64_t frame_id);
  void Reset() { have_prev_ = false; }

 private:
  bool have_prev_ = false;
  uint64_t prev_ = 0;
};

// Running estimate of host_ns - camera_ns (both ns). The transport only adds delay, so the
// smallest difference seen is the best estimate; it leaks upwards by `leak_ns_per_s` of camera
// time so that clock drift in either direction is followed.
class ClockOffsetEstimator {
 public:
  explicit ClockOffsetEstimator(int64_t leak_ns_per_s = 20'000) : leak_(leak_ns_per_s) {}
  // One frame: camera timestamp and host arrival. Returns the current offset.
  int64_t Update(int64_t camera_ns, int64_t host_ns);
  int64_t offset_ns() const { return offset_; }
  bool valid() const { return valid_; }
  void Reset() { valid_ = false; }

 private:
  int64_t leak_;
  bool valid_ = false;
  int64_t offset_ = 0;
  int64_t last_camera_ns_ = 0;
};

// Camera pixel formats the backend accepts, and how each becomes 8-bit grey:
//  Mono8: as is (streamed straight into the pool buffer, no copy);
//  Mono10/Mono12/Mono16 (16-bit little-endian words): shifted right by 2/4/8 bits, i.e. the
//    8 most significant bits of the sensor's range are kept;
//  Bayer{RG,GR,GB,BG}8: demosaiced to grey (OpenCV's Bayer -> GRAY);
//  RGB8 / BGR8: weighted grey (0.299 R + 0.587 G + 0.114 B).
enum class CameraPixels {
  kMono8,
  kMono10,
  kMono12,
  kMono16,
  kBayerRG8,
  kBayerGR8,
  kBayerGB8,
  kBayerBG8,
  kRGB8,
  kBGR8
};
// From the GenICam PixelFormat name ("Mono8", "BayerRG8", ...); false if not supported.
bool CameraPixelsFromName(const std::string& name, CameraPixels* out);
const char* CameraPixelsName(CameraPixels p);
int CameraBytesPerPixel(CameraPixels p);
// Converts one width x height image (src rows packed) into dst (Mono8, dst_stride per row).
void ConvertToMono8(CameraPixels p, const uint8_t* src, int width, int height, uint8_t* dst,
                    int dst_stride);

}  // namespace mct::capture
