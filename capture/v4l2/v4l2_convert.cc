// V4L2 payload conversions to 8-bit grey (see v4l2_convert.h).
#include "capture/v4l2/v4l2_convert.h"

#include <cstring>

#include "capture/imageio/image_io.h"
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

// Through the image I/O plugin (capture/imageio): linking imgcodecs here would load GDAL and
// its dependency tree (~40 MB RSS) into mctrackd. Decoded straight into the pool buffer; a frame
// that does not decode, or decodes to another size, is an error (the buffer is not used).
bool DecodeJpeg(const uint8_t* src, size_t bytesused, cv::Mat& dst, std::string* why) {
  const auto plugin = imageio::DefaultImageIoPlugin();
  if (!plugin.ok()) return Fail(why, "MJPEG needs the " + plugin.error().message);
  cv::Mat into = dst;  // a header on the same buffer
  if (auto st = imageio::DecodeImageInto(**plugin, src, bytesused, imageio::Pixel::kGray, &into);
      !st.ok())
    return Fail(why, "MJPEG frame does not decode: " + st.error().message);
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
