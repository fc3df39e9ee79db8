// Image and video file I/O without linking OpenCV's imgcodecs/videoio: their dependency tree
// (GDAL, libav*) adds ~60 MB RSS to every process that links them, so the codecs live in a
// plugin (mct_imageio_opencv, capture/imageio/plugin/) dlopen'ed on the first call here.
// Lookup, once per process (thread-safe): $MCT_IMAGEIO_PLUGIN if set (then only that path),
// else <dir of /proc/self/exe>/../lib/mctrack/<plugin file> (build tree and install alike).
// Pixels: 8-bit gray (CV_8UC1) or BGR (CV_8UC3), as cv::imread; errors name the file and why.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/base/result.h"

struct MctImageioPluginTable;
struct MctImageioVideo;

namespace mct::imageio {

enum class Pixel { kGray, kBgr };

// A loaded plugin (never unloaded: OpenCV's libraries stay mapped until exit).
class Plugin {
 public:
  const std::string& path() const { return path_; }
  const std::string& description() const { return description_; }
  const MctImageioPluginTable& table() const { return *table_; }

 private:
  friend Result<const Plugin*> LoadImageIoPlugin(const std::string& path);
  std::string path_, description_;
  const MctImageioPluginTable* table_ = nullptr;
};

// dlopens the plugin at path and checks its ABI version. Each call loads anew (no caching);
// the returned object lives until exit. Errors: file missing, not loadable (dlerror), no entry
// point, ABI version mismatch.
Result<const Plugin*> LoadImageIoPlugin(const std::string& path);

// Where the plugin is looked for now (reads $MCT_IMAGEIO_PLUGIN on each call).
std::vector<std::string> ImageIoPluginCandidates();
// Whether a candidate exists, without loading it (a service that only writes images on request
// checks this at start instead of mapping the codecs); the "not found" error otherwise.
Status ImageIoPluginPresent();
// Loads the first candidate that exists; "image I/O plugin not found: looked in ..." otherwise.
// Uncached (for tests); DefaultImageIoPlugin() is its cached result.
Result<const Plugin*> FindImageIoPlugin();
// The process-wide plugin, found on first use (std::call_once); a failure is cached too.
Result<const Plugin*> DefaultImageIoPlugin();

// Decodes an image file (PNG, JPEG, ... as OpenCV imgcodecs reads them).
Result<cv::Mat> ReadImage(const std::string& path, Pixel pixel);
Result<cv::Mat> ReadImage(const Plugin& plugin, const std::string& path, Pixel pixel);
inline Result<cv::Mat> ReadImageGray(const std::string& path) {
  return ReadImage(path, Pixel::kGray);
}
// Decodes an encoded image in memory (a JPEG, e.g. a V4L2 MJPEG frame) straight into *dst's
// buffer, which must already have the decoded size and the type of `pixel` (8-bit grey or BGR):
// no allocation by the host. An image of another size is an error ("decoded 320x240, expected
// 640x480"), *dst untouched.
Status DecodeImageInto(const Plugin& plugin, const uint8_t* data, size_t size, Pixel pixel,
                       cv::Mat* dst);
// Encodes image in the format of path's extension (.png, .jpg, ...).
Status WriteImage(const std::string& path, const cv::Mat& image);
Status WriteImage(const Plugin& plugin, const std::string& path, const cv::Mat& image);

// Sequential decoding of a video file (cv::VideoCapture in the plugin).
class VideoReader {
 public:
  static Result<VideoReader> Open(const std::string& path);
  static Result<VideoReader> Open(const Plugin& plugin, const std::string& path);
  VideoReader(VideoReader&&) noexcept;
  VideoReader& operator=(VideoReader&&) noexcept;
  ~VideoReader();

  const std::string& path() const { return path_; }
  int64_t frame_count() const { return frame_count_; }  // container's count; < 0 unknown
  double fps() const { return fps_; }                   // <= 0 unknown
  // Next frame into *frame: true, or false at the end of the video.
  Result<bool> Read(cv::Mat* frame, Pixel pixel = Pixel::kBgr);

 private:
  VideoReader() = default;
  void Close();
  const Plugin* plugin_ = nullptr;
  MctImageioVideo* video_ = nullptr;
  std::string path_;
  int64_t frame_count_ = -1;
  double fps_ = 0.0;
};

}  // namespace mct::imageio
