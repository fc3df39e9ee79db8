// Frame-id gaps, clock offset and pixel conversion of the Aravis backend (aravis_frames.h).
#include "capture/aravis/aravis_frames.h"

#include <algorithm>
#include <cstring>

#include <opencv2/imgproc.hpp>

namespace mct::capture {

uint64_t FrameIdTracker::Next(uint64_t id) {
  constexpr uint64_t kMax16 = 65535;
  uint64_t lost = 0;
  if (have_prev_ && id > kMax16) {
    lost = id > prev_ ? id - prev_ - 1 : 0;  // extended ids do not wrap
  } else if (have_prev_ && id != 0 && prev_ != 0 && prev_ <= kMax16) {
    // 16-bit ids on a circle of 65535 (0 is never sent: 65535 -> 1); a step of more than half
    // the circle is a step back (a reset camera), nothing seen lost.
    const uint64_t step = (id + kMax16 - prev_) % kMax16;  // 1 = the next frame
    if (step > 1 && step <= kMax16 / 2) lost = step - 1;
  }
  have_prev_ = true;
  prev_ = id;
  return lost;
}

int64_t ClockOffsetEstimator::Update(int64_t camera_ns, int64_t host_ns) {
  const int64_t sample = host_ns - camera_ns;
  if (!valid_) {
    valid_ = true;
    offset_ = sample;
  } else {
    const int64_t dt = std::max<int64_t>(0, camera_ns - last_camera_ns_);
    offset_ += static_cast<int64_t>(static_cast<double>(dt) * 1e-9 * static_cast<double>(leak_));
    offset_ = std::min(offset_, sample);
  }
  last_camera_ns_ = camera_ns;
  return offset_;
}

namespace {
struct PixelName {
  CameraPixels p;
  const char* name;
  int bytes;
};
constexpr PixelName kPixels[] = {
    {CameraPixels::kMono8, "Mono8", 1},       {CameraPixels::kMono10, "Mono10", 2},
    {CameraPixels::kMono12, "Mono12", 2},     {CameraPixels::kMono16, "Mono16", 2},
    {CameraPixels::kBayerRG8, "BayerRG8", 1}, {CameraPixels::kBayerGR8, "BayerGR8", 1},
    {CameraPixels::kBayerGB8, "BayerGB8", 1}, {CameraPixels::kBayerBG8, "BayerBG8", 1},
    {CameraPixels::kRGB8, "RGB8", 3},         {CameraPixels::kBGR8, "BGR8", 3},
};

void ShiftMono16(const uint8_t* src, int width, int height, int shift, uint8_t* dst, int stride) {
  for (int y = 0; y < height; ++y) {
    const uint8_t* s = src + static_cast<size_t>(y) * width * 2;
    uint8_t* d = dst + static_cast<size_t>(y) * stride;
    for (int x = 0; x < width; ++x) {
      const unsigned v = s[2 * x] | (static_cast<unsigned>(s[2 * x + 1]) << 8);
      d[x] = static_cast<uint8_t>(std::min(255u, v >> shift));
    }
  }
}
}  // namespace

bool CameraPixelsFromName(const std::string& name, CameraPixels* out) {
  for (const auto& e : kPixels)
    if (name == e.name) {
      *out = e.p;
      return true;
    }
  return false;
}

const char* CameraPixelsName(CameraPixels p) { return kPixels[static_cast<int>(p)].name; }
int CameraBytesPerPixel(CameraPixels p) { return kPixels[static_cast<int>(p)].bytes; }

void ConvertToMono8(CameraPixels p, const uint8_t* src, int width, int height, uint8_t* dst,
                    int dst_stride) {
  const cv::Mat out(height, width, CV_8UC1, dst, static_cast<size_t>(dst_stride));
  auto in = [&](int type) {
    return cv::Mat(height, width, type, const_cast<uint8_t*>(src));  // read only
  };
  switch (p) {
    case CameraPixels::kMono8:
      in(CV_8UC1).copyTo(out);
      return;
    case CameraPixels::kMono10:
      return ShiftMono16(src, width, height, 2, dst, dst_stride);
    case CameraPixels::kMono12:
      return ShiftMono16(src, width, height, 4, dst, dst_stride);
    case CameraPixels::kMono16:
      return ShiftMono16(src, width, height, 8, dst, dst_stride);
    // OpenCV names a Bayer pattern by the second row's second and third pixels, GenICam by the
    // first row's first two: GenICam BayerRG is OpenCV's BayerBG, and so on.
    case CameraPixels::kBayerRG8:
      return cv::cvtColor(in(CV_8UC1), out, cv::COLOR_BayerBG2GRAY);
    case CameraPixels::kBayerGR8:
      return cv::cvtColor(in(CV_8UC1), out, cv::COLOR_BayerGB2GRAY);
    case CameraPixels::kBayerGB8:
      return cv::cvtColor(in(CV_8UC1), out, cv::COLOR_BayerGR2GRAY);
    case CameraPixels::kBayerBG8:
      return cv::cvtColor(in(CV_8UC1), out, cv::COLOR_BayerRG2GRAY);
    case CameraPixels::kRGB8:
      return cv::cvtColor(in(CV_8UC3), out, cv::COLOR_RGB2GRAY);
    case CameraPixels::kBGR8:
      return cv::cvtColor(in(CV_8UC3), out, cv::COLOR_BGR2GRAY);
  }
}

}  // namespace mct::capture
