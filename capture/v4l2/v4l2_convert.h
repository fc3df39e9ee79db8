// V4L2 payload -> 8-bit grey pool image, per format (see v4l2_source.h for the rules: GREY as
// is, Y16 >> 8, YUYV's Y, MJPEG decoded). Separate from the source so tests can check each one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace mct::capture {

enum class V4l2Format;

// Converts `bytesused` bytes at `src` (rows `bytesperline` apart) into `dst` (CV_8UC1, the
// frame's size, its memory kept: MJPEG of another size is an error, never a reallocation).
// False with the reason when the payload is short or does not decode.
bool ConvertV4l2ToGrey(V4l2Format format, const uint8_t* src, size_t bytesused,
                       uint32_t bytesperline, cv::Mat& dst, std::string* why);

}  // namespace mct::capture
