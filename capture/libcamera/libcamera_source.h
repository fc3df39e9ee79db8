// libcamera camera backend (libcamera 0.0.3, Debian 12): one LibcameraSource per camera id.
// Configure: the process's one CameraManager (shared by every source, started once) -> get(id)
// (unknown id: an error listing the cameras present) -> acquire -> generateConfiguration(role)
// with the pixel format and size asked for (validate() adjusting either is an error) ->
// configure -> FrameBufferAllocator -> one request per buffer, each buffer's dma-buf planes
// mmapped once. Start connects requestCompleted, starts the camera with the controls (exposure,
// gain, frame duration) and queues every request. The completion slot runs on libcamera's
// thread and does O(1) work: it puts the request on a bounded hand-off list and wakes the
// source's thread, which converts the frame into a pool buffer (R8 as is, YUYV's Y, MJPEG
// decoded; the V4L2 backend's conversions), then reuses and requeues the request. A slow
// consumer never stalls libcamera's thread (that would stall every camera of the manager).
//
// Timestamps: controls::SensorTimestamp from the request's metadata (the buffer's timestamp if
// absent), in ns. libcamera documents CLOCK_BOOTTIME; its V4L2 pipelines (uvcvideo, simple) copy
// the kernel's CLOCK_MONOTONIC buffer stamp. A stamp further than 1 s from the host's
// CLOCK_MONOTONIC at completion is taken to be on another clock: the host arrival time is used
// instead, with one notice. FrameMetadata::sequence is the buffer's sequence relative to the
// first frame (gaps = frames lost, counted in frames_lost()); cancelled requests are dropped;
// buffers with FrameError are skipped and counted. A disconnected camera -> `error`; the next
// Start (the daemon's re-arm) gets, acquires and configures it again.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/source/camera_source.h"
#include "capture/v4l2/frame_sequence.h"

namespace libcamera {
class Camera;
class CameraManager;
class FrameBufferAllocator;
class Request;
class Stream;
}  // namespace libcamera

namespace mct::capture {

enum class LibcameraRole { kRaw, kViewfinder };

struct LibcameraOptions {
  std::string camera;  // libcamera camera id
  LibcameraRole role = LibcameraRole::kRaw;
  std::string format = "R8";          // R8, YUYV or MJPEG
  int buffers = 4;                    // buffers = requests in flight, 2..32
  double fps = 0.0;                   // > 0: controls::FrameDurationLimits = 1/fps
  std::optional<double> exposure_us;  // controls::ExposureTime, with AeEnable = false
  std::optional<double> gain;         // controls::AnalogueGain (factor >= 1)
  bool Check(std::string* why = nullptr) const;
};

// Camera ids the process's CameraManager sees (starts it if needed), or an Error.
Result<std::vector<std::string>> ListLibcameraCameras();

class LibcameraSource final : public CameraSource {
 public:
  explicit LibcameraSource(LibcameraOptions options);
  ~LibcameraSource() override;

  const LibcameraOptions& options() const { return options_; }
  uint64_t frames_lost() const { return lost_.load(std::memory_order_relaxed); }
  uint64_t error_frames() const { return error_frames_.load(std::memory_order_relaxed); }

 protected:
  Status OnConfigure(const SourceConfig& config) override;
  Status OnStart() override;
  void OnStop() override;

 private:
  Error Fail(const std::string& what) const;  // "camera 'ID': libcamera camera 'X': what"
  Status Setup(const SourceConfig& config);   // get, acquire, configure, buffers, requests
  Status MapBuffers();
  void Teardown();
  void OnRequestCompleted(libcamera::Request* request);  // libcamera's thread: O(1)
  void OnDisconnected();
  void Run();  // the source's thread: convert, requeue
  void HandleRequest(libcamera::Request* request, FrameSequence* sequence);

  const LibcameraOptions options_;
  std::shared_ptr<libcamera::CameraManager> manager_;
  std::shared_ptr<libcamera::Camera> camera_;
  bool acquired_ = false;
  std::atomic<bool> reopen_{false};  // disconnected: the next Start gets the camera again
  std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
  libcamera::Stream* stream_ = nullptr;
  unsigned int stride_ = 0;
  std::vector<std::unique_ptr<libcamera::Request>> requests_;
  struct Map {
    void* addr = nullptr;
    size_t length = 0;
  };
  std::vector<Map> maps_;               // every mmap, for Teardown
  std::vector<const uint8_t*> planes_;  // per buffer (cookie): its plane 0's pixels
  std::vector<size_t> plane_length_;

  std::mutex mu_;  // the hand-off list between libcamera's thread and Run
  std::condition_variable cv_;
  std::vector<libcamera::Request*> ready_;  // capacity = requests, never reallocates
  bool quit_ = false;
  std::thread thread_;
  bool noted_clock_ = false;  // Run's state, reset at Start
  std::atomic<uint64_t> lost_{0}, error_frames_{0};
};

}  // namespace mct::capture
