// The OpenCV image I/O plugin: cv::imread / cv::imwrite / cv::VideoCapture behind the C table
// of capture/imageio/imageio_abi.h. Every entry catches exceptions (none may cross the C
// boundary) and reports them in err. Decoded images are copied once into the host's buffer.
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/imageio/imageio_abi.h"

struct MctImageioVideo {
  cv::VideoCapture cap;
};

namespace {

int SetError(char* err, size_t err_size, const std::string& message) {
  if (err != nullptr && err_size > 0) std::snprintf(err, err_size, "%s", message.c_str());
  return MCT_IMAGEIO_ERROR;
}

// Converts a decoded frame to the asked pixel layout and copies it into the host's buffer.
int Deliver(const cv::Mat& decoded, int pixel, MctImageioAlloc alloc, void* ctx, char* err,
            size_t err_size) {
  cv::Mat m = decoded;
  if (pixel == MCT_IMAGEIO_GRAY && m.channels() == 3) cv::cvtColor(decoded, m, cv::COLOR_BGR2GRAY);
  if (pixel == MCT_IMAGEIO_GRAY && m.channels() == 4) cv::cvtColor(decoded, m, cv::COLOR_BGRA2GRAY);
  if (pixel == MCT_IMAGEIO_BGR && m.channels() == 1) cv::cvtColor(decoded, m, cv::COLOR_GRAY2BGR);
  size_t step = 0;
  unsigned char* dst = alloc(ctx, m.rows, m.cols, m.type(), &step);
  if (dst == nullptr) return SetError(err, err_size, "cannot allocate the decoded image");
  const size_t row_bytes = m.cols * m.elemSize();
  for (int y = 0; y < m.rows; ++y) std::memcpy(dst + y * step, m.ptr(y), row_bytes);
  return MCT_IMAGEIO_OK;
}

int ReadImage(const char* path, int pixel, MctImageioAlloc alloc, void* ctx, char* err,
              size_t err_size) {
  try {
    const int flags = pixel == MCT_IMAGEIO_GRAY ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR;
    const cv::Mat m = cv::imread(path, flags);
    if (m.empty()) return SetError(err, err_size, "not a decodable image (OpenCV imgcodecs)");
    return Deliver(m, pixel, alloc, ctx, err, err_size);
  } catch (const cv::Exception& e) {
    return SetError(err, err_size, e.err);  // the one-line reason, not what()'s report
  } catch (const std::exception& e) {
    return SetError(err, err_size, e.what());
  }
}

int DecodeImage(const unsigned char* data, size_t size, int pixel, MctImageioAlloc alloc, void* ctx,
                char* err, size_t err_size) {
  try {
    if (size == 0 || size > static_cast<size_t>(INT32_MAX))
      return SetError(err, err_size, "not a decodable image (empty or over 2 GB)");
    const cv::Mat in(1, static_cast<int>(size), CV_8UC1, const_cast<unsigned char*>(data));
    const int flags = pixel == MCT_IMAGEIO_GRAY ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR;
    const cv::Mat m = cv::imdecode(in, flags);
    if (m.empty()) return SetError(err, err_size, "not a decodable image (OpenCV imgcodecs)");
    return Deliver(m, pixel, alloc, ctx, err, err_size);
  } catch (const cv::Exception& e) {
    return SetError(err, err_size, e.err);
  } catch (const std::exception& e) {
    return SetError(err, err_size, e.what());
  }
}

int WriteImage(const char* path, int rows, int cols, int cv_type, size_t step,
               const unsigned char* data, char* err, size_t err_size) {
  try {
    const cv::Mat m(rows, cols, cv_type, const_cast<unsigned char*>(data), step);
    if (!cv::imwrite(path, m)) return SetError(err, err_size, "cannot write (OpenCV imgcodecs)");
    return MCT_IMAGEIO_OK;
  } catch (const cv::Exception& e) {
    return SetError(err, err_size, e.err);  // the one-line reason, not what()'s report
  } catch (const std::exception& e) {
    return SetError(err, err_size, e.what());
  }
}

MctImageioVideo* VideoOpen(const char* path, char* err, size_t err_size) {
  try {
    auto v = std::make_unique<MctImageioVideo>();
    // File backends only, in this order: with CAP_ANY a file OpenCV cannot read is offered to
    // every backend, camera ones too (GPHOTO2 enumerates USB devices through libusb and leaks
    // its device list; GStreamer scans its plugin registry), which takes seconds and depends on
    // what is plugged in. FFmpeg reads every container we record; OpenCV's own MJPEG reader is
    // the fallback for MJPEG AVI when FFmpeg is missing.
    for (const int api : {cv::CAP_FFMPEG, cv::CAP_OPENCV_MJPEG})
      if (v->cap.open(path, api)) return v.release();
    SetError(err, err_size, "cannot open the video (OpenCV videoio)");
  } catch (const cv::Exception& e) {
    SetError(err, err_size, e.err);  // the one-line reason, not what()'s multi-line report
  } catch (const std::exception& e) {
    SetError(err, err_size, e.what());
  }
  return nullptr;
}

void VideoInfo(MctImageioVideo* v, int64_t* frame_count, double* fps) {
  // CAP_PROP_FRAME_COUNT is the container's estimate (0 or -1 when it has none).
  const double n = v->cap.get(cv::CAP_PROP_FRAME_COUNT);
  *frame_count = n > 0 ? static_cast<int64_t>(n + 0.5) : -1;
  *fps = v->cap.get(cv::CAP_PROP_FPS);
}

int VideoRead(MctImageioVideo* v, int pixel, MctImageioAlloc alloc, void* ctx, char* err,
              size_t err_size) {
  try {
    cv::Mat frame;
    if (!v->cap.read(frame) || frame.empty()) return MCT_IMAGEIO_END;
    return Deliver(frame, pixel, alloc, ctx, err, err_size);
  } catch (const cv::Exception& e) {
    return SetError(err, err_size, e.err);  // the one-line reason, not what()'s report
  } catch (const std::exception& e) {
    return SetError(err, err_size, e.what());
  }
}

void VideoClose(MctImageioVideo* v) { delete v; }

const MctImageioPluginTable kTable = {
    MCT_IMAGEIO_ABI_VERSION,
    sizeof(MctImageioPluginTable),
    "OpenCV " CV_VERSION " imgcodecs + videoio",
    ReadImage,
    WriteImage,
    VideoOpen,
    VideoInfo,
    VideoRead,
    VideoClose,
    DecodeImage,
};

}  // namespace

extern "C" __attribute__((visibility("default"))) const MctImageioPluginTable* mct_imageio_plugin(
    void) {
  return &kTable;
}
