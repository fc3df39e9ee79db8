// V4L2 camera backend: one V4l2Source per /dev/videoN, through the device seam (v4l2_device.h).
// Configure opens the node O_NONBLOCK, checks it is a streaming capture device (single- or
// multi-planar), sets the format (read back: a size or format the driver changes is an error),
// the frame rate (VIDIOC_S_PARM when the driver offers it), exposure and gain (range-checked
// against VIDIOC_QUERYCTRL), requests >= 4 MMAP buffers and maps them. Start queues every buffer
// and starts streaming; the source's thread polls, dequeues until EAGAIN, converts each frame
// into a pool buffer and requeues the driver buffer at once (no driver buffer is held while the
// consumer works). Pixel formats -> 8-bit grey: GREY as is; Y16 (16-bit little endian) keeps
// its 8 most significant bits (v >> 8); YUYV keeps Y; MJPEG is decoded by the image I/O plugin
// (libjpeg allocates per frame) and copied into the pool buffer.
//
// Timestamps (FrameMetadata::trigger_ns): the driver's buffer timestamp when its clock is
// CLOCK_MONOTONIC (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC). With V4L2_BUF_FLAG_TSTAMP_SRC_SOE (UVC)
// that is the start of exposure; with _EOF (the default, e.g. vivid) it is the end of the frame
// (last line received), which is later than the start of exposure by exposure + readout: the
// driver does not say by how much, so it is NOT corrected (last_timestamp_source() tells which).
// A driver whose clock is not monotonic (TIMESTAMP_UNKNOWN / COPY) gets the host's
// CLOCK_MONOTONIC at dequeue instead, with one notice. FrameMetadata::sequence counts from 0 at
// the first frame of a run and keeps the driver's gaps; source_frame is the driver's sequence.
// Faults: buffers flagged V4L2_BUF_FLAG_ERROR are requeued, skipped and counted
// (frames_skipped); sequence gaps are counted as lost frames (stats(); a notice at most once a
// second names them for the log); ENODEV on poll or DQBUF
// (device unplugged) puts the source in `error`, and the next Start reopens the node.
// The node stays open while the source is configured (also after Close, until the next
// Configure or the destructor: CameraSource has no close hook).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "capture/source/camera_source.h"
#include "capture/v4l2/frame_sequence.h"
#include "capture/v4l2/v4l2_device.h"

namespace mct::capture {

enum class V4l2Format { kGrey, kY16, kYuyv, kMjpeg };
const char* V4l2FormatName(V4l2Format format);  // "GREY", "Y16", "YUYV", "MJPEG"
std::optional<V4l2Format> V4l2FormatFromName(std::string_view name);
uint32_t V4l2FourCc(V4l2Format format);  // V4L2_PIX_FMT_*

struct V4l2Options {
  std::string device;  // the node, /dev/videoN
  V4l2Format format = V4l2Format::kGrey;
  int buffers = 4;                    // driver buffers requested, >= 4 (it may grant more)
  double fps = 0.0;                   // > 0: requested with VIDIOC_S_PARM; 0: the driver's rate
  std::optional<double> exposure_us;  // V4L2_CID_EXPOSURE_ABSOLUTE (100 us units), manual mode
  std::optional<int64_t> gain;        // V4L2_CID_GAIN, in the driver's units
  int poll_timeout_ms = 50;           // stop latency and watchdog period of the capture thread
  bool Check(std::string* why = nullptr) const;
};

// Counted by the capture thread since Configure (atomics, read from any thread).
struct V4l2Stats {
  uint64_t frames_lost = 0;            // frames the driver numbered but never delivered (seq. gaps)
  uint64_t sequence_gaps = 0;          // gap events
  uint64_t error_buffers = 0;          // V4L2_BUF_FLAG_ERROR buffers skipped
  uint64_t bad_payload = 0;            // frames whose data could not be converted (short, bad JPEG)
  uint64_t timestamp_regressions = 0;  // a frame not later than the previous one
};

enum class V4l2TimestampSource { kUnknown, kEndOfFrame, kStartOfExposure, kHostArrival };
const char* V4l2TimestampSourceName(V4l2TimestampSource s);  // "unknown", "eof", "soe", "host"

class V4l2Source final : public CameraSource {
 public:
  V4l2Source(V4l2Options options, std::shared_ptr<V4l2Device> device = SystemV4l2Device());
  ~V4l2Source() override;

  const V4l2Options& options() const { return options_; }
  V4l2Stats stats() const;
  V4l2TimestampSource last_timestamp_source() const { return ts_source_.load(); }
  bool multiplanar() const { return mplane_; }
  int driver_buffers() const { return static_cast<int>(maps_.size()); }
  double actual_fps() const { return actual_fps_; }  // read back from VIDIOC_G_PARM; 0 unknown

 protected:
  Status OnConfigure(const SourceConfig& config) override;
  Status OnStart() override;
  void OnStop() override;

 private:
  struct Mapping {
    void* addr = nullptr;
    size_t length = 0;
  };
  Error Fail(const std::string& what) const;     // "DEVICE: what"
  Error Errno(const std::string& call) const;    // "DEVICE: CALL failed: strerror"
  int Xioctl(unsigned long request, void* arg);  // retries EINTR
  Status OpenAndSetup(const SourceConfig& config);
  Status CheckCapabilities();
  Status SetFormat(const SourceConfig& config);
  Status SetFrameRate();
  Status SetControl(uint32_t id, const char* name, int64_t value, const std::string& what);
  Status SetControls();
  Status MapBuffers();
  void Teardown();  // unmap, free the driver's buffers, close
  Status QueueBuffer(uint32_t index);
  void Run();
  enum class Dequeued { kFrame, kEmpty, kFault };  // kFault: reported, the thread ends
  Dequeued DequeueOne();  // one DQBUF (kEmpty on EAGAIN), the frame handled, requeued
  void HandleFrame(const uint8_t* data, size_t bytesused, uint32_t sequence, uint32_t flags,
                   int64_t timestamp_ns);

  const V4l2Options options_;
  const std::shared_ptr<V4l2Device> dev_;
  int fd_ = -1;
  bool mplane_ = false;
  uint32_t buf_type_ = 0;
  uint32_t bytesperline_ = 0;
  uint32_t sizeimage_ = 0;
  double actual_fps_ = 0.0;
  std::vector<Mapping> maps_;
  bool reopen_ = false;  // the node vanished: the next Start reopens it
  std::atomic<bool> quit_{false};
  std::thread thread_;
  // Capture thread state (reset at Start).
  FrameSequence sequence_;
  int64_t last_ts_ = 0;
  int64_t last_lost_notice_ns_ = 0;
  bool noted_clock_ = false;
  std::atomic<V4l2TimestampSource> ts_source_{V4l2TimestampSource::kUnknown};
  std::atomic<uint64_t> lost_{0}, gaps_{0}, error_bufs_{0}, bad_{0}, regressions_{0};
};

}  // namespace mct::capture
