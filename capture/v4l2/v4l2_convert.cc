// V4L2 payload conversions to 8-bit grey (see v4l2_convert.h).
#include "capture/v4l2/v4l2_convert.h"

#include <cstring>

#include <opencv2/imgcodecs.hpp>

#include "capture/v4l2/v4l2_source.h"

namespace mct::capture {
namespace {

int BytesPerSourcePixel(V4l2Format format) {
  return format == V4l2Format::kGrey ? 1 : 2;  // Y16 and YUYV: 2 bytes per pixel
}

bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}

// Decoded into a fresh image, then copied: imdecode's in-place form (dst argument) leaves dst
// untouched on some failures, which would pass the previous frame on as this one.
bool DecodeJpeg(const uint8_t* src, size_t bytesused, cv::Mat& dst, std::string* why) {
  const cv::Mat in(1, static_cast<int>(bytesused), CV_8UC1, const_cast<uint8_t*>(src));
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(in, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return Fail(why, std::string("MJPEG frame does not decode: ") + e.what());
  }
  if (decoded.empty()) return Fail(why, "MJPEG frame does not decode");
  if (decoded.size() != dst.size())
    return Fail(why, "MJPEG frame is " + std::to_string(decoded.cols) + "x" +
                         std::to_string(decoded.rows) + ", not " + std::to_string(dst.cols) + "x" +
                         std::to_string(dst.rows));
  decoded.copyTo(dst);  // same size and type: into the pool buffer, no reallocation
  return true;
}

}  // namespace

bool ConvertV4l2ToGrey(V4l2Format format, const uint8_t* src, size_t bytesused,
                       uint32_t bytesperline, cv::Mat& dst, std::string* why) {
  if (format == V4l2Format::kMjpeg) return DecodeJpeg(src, bytesused, dst, why);
  const int w = dst.cols, h = dst.rows;
  const size_t row_bytes = static_cast<size_t>(w) * BytesPerSourcePixel(format);
  if (bytesperline < row_bytes)
    return Fail(why,
                "bytesperline " + std::to_string(bytesperline) + " < " + std::to_string(row_bytes));
  const size_t need = static_cast<size_t>(bytesperline) * (h - 1) + row_bytes;
  if (bytesused < need)
    return Fail(why, "short frame: " + std::to_string(bytesused) + " bytes, " +
                         std::to_string(need) + " expected");
  for (int y = 0; y < h; ++y) {
    const uint8_t* s = src + static_cast<size_t>(y) * bytesperline;
    uint8_t* d = dst.ptr<uint8_t>(y);
    switch (format) {
      case V4l2Format::kGrey:
        std::memcpy(d, s, w);
        break;
      case V4l2Format::kY16:  // little endian: the high byte is the second one
        for (int x = 0; x < w; ++x) d[x] = s[2 * x + 1];
        break;
      case V4l2Format::kYuyv:  // Y0 U Y1 V
        for (int x = 0; x < w; ++x) d[x] = s[2 * x];
        break;
      case V4l2Format::kMjpeg:
        break;
    }
  }
  return true;
}

}  // namespace mct::capture
