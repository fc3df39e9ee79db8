// An in-process V4L2 capture node for the V4L2 backend's unit tests: implements the ioctls
// V4l2Source uses (QUERYCAP, ENUM_FMT, S_FMT, G/S_PARM, REQBUFS, QUERYBUF, QBUF, DQBUF,
// STREAMON/OFF, QUERYCTRL, S/G_CTRL) on MMAP buffers of its own memory, single- or
// multi-planar. Frames come when the test calls Produce(): like a driver, it fills the oldest
// queued buffer (no buffer queued: the frame is dropped, its sequence number used up) with a
// known pattern (Pixel) in the configured format. Faults on request: sequence jumps, ERROR
// flags, spurious poll wake-ups (DQBUF then says EAGAIN), the node vanishing (ENODEV).
#pragma once

#include <linux/videodev2.h>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "capture/v4l2/v4l2_device.h"

namespace mct::capture::testing {

struct FakeV4l2Config {
  std::string path = "/dev/video0";
  uint32_t caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;  // device_caps of the node
  std::vector<uint32_t> formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV,
                                   V4L2_PIX_FMT_MJPEG};
  uint32_t width = 64, height = 48;  // the one size offered: S_FMT adjusts to it
  uint32_t row_padding = 0;          // bytesperline = width * bpp + row_padding
  uint32_t data_offset = 0;          // multi-planar: payload offset in the plane
  uint32_t max_buffers = 16;         // REQBUFS grants at most this many
  uint32_t timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  bool timeperframe = true;  // V4L2_CAP_TIMEPERFRAME
  // Controls offered: id -> [min, max]; V4L2_CID_EXPOSURE_AUTO is a menu (MANUAL = 1).
  std::map<uint32_t, std::pair<int32_t, int32_t>> controls = {
      {V4L2_CID_GAIN, {0, 255}},
      {V4L2_CID_EXPOSURE_ABSOLUTE, {1, 5000}},
      {V4L2_CID_EXPOSURE_AUTO, {0, 3}}};
};

struct FakeFrame {
  uint32_t skip = 0;     // sequence numbers used up before this frame (drops upstream)
  uint32_t flags = 0;    // extra buffer flags, e.g. V4L2_BUF_FLAG_ERROR
  int64_t time_ns = -1;  // buffer timestamp; < 0: 1000 s + sequence * 10 ms
  bool corrupt = false;  // MJPEG: garbage instead of a JPEG; others: bytesused = 1
};

class FakeV4l2Device final : public V4l2Device {
 public:
  explicit FakeV4l2Device(FakeV4l2Config config);
  ~FakeV4l2Device() override;

  // The 8-bit value every format encodes for pixel (x, y) of frame `sequence`.
  static uint8_t Pixel(int x, int y, uint32_t sequence) {
    return static_cast<uint8_t>(x + y + sequence % 64);
  }
  // Test side, any thread. Produce: false when no buffer was queued (frame dropped).
  bool Produce(const FakeFrame& frame = {});
  void Vanish();    // the node is unplugged: poll POLLERR|POLLHUP, every call ENODEV, Open fails
  void Reappear();  // plugged in again (a new open works)
  void SpuriousWakeups(int n);  // the next n polls say readable with nothing to dequeue
  int queued() const;           // buffers queued, waiting for a frame
  bool streaming() const;
  int opens() const;
  int mapped() const;  // live mmaps
  uint32_t next_sequence() const;
  int32_t control(uint32_t id) const;  // last value set (0 if never)
  double fps() const;

  // V4l2Device
  int Open(const char* path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) override;
  int Munmap(void* addr, size_t length) override;
  int Poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override;

 private:
  struct Buffer {
    std::vector<uint8_t> mem;
    bool queued = false, done = false;
    uint32_t bytesused = 0, sequence = 0, flags = 0;
    int64_t time_ns = 0;
  };
  int IoctlLocked(unsigned long request, void* arg);
  int Format(v4l2_format* f);
  int Reqbufs(v4l2_requestbuffers* r);
  int Querybuf(v4l2_buffer* b);
  int Qbuf(v4l2_buffer* b);
  int Dqbuf(v4l2_buffer* b);
  int Queryctrl(v4l2_queryctrl* q);
  int Parm(v4l2_streamparm* p, bool set);
  void Fill(Buffer& b, const FakeFrame& frame);
  bool Multiplanar() const { return (config_.caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0; }
  uint32_t Type() const;
  uint32_t BytesPerLine() const;
  uint32_t SizeImage() const;

  const FakeV4l2Config config_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool open_ = false, vanished_ = false, streaming_ = false;
  int opens_ = 0, mapped_ = 0, spurious_ = 0;
  uint32_t pixfmt_ = 0;
  uint32_t sequence_ = 0;
  uint32_t fps_num_ = 1, fps_den_ = 30;
  std::vector<Buffer> bufs_;
  std::deque<int> queue_;  // queued, in order
  std::deque<int> done_;   // filled, waiting for DQBUF
  std::map<uint32_t, int32_t> values_;
};

}  // namespace mct::capture::testing
