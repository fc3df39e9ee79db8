// In-process fake V4L2 capture node (see fake_v4l2_device.h).
#include "tests/v4l2/fake_v4l2_device.h"

#include <sys/mman.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include <opencv2/imgcodecs.hpp>

namespace mct::capture::testing {
namespace {

constexpr int kFd = 42;
constexpr uint32_t kOffsetStep = 1u << 24;  // mmap offset of buffer i: i * kOffsetStep

int Err(int e) {
  errno = e;
  return -1;
}

}  // namespace

FakeV4l2Device::FakeV4l2Device(FakeV4l2Config config) : config_(std::move(config)) {
  pixfmt_ = config_.formats.empty() ? 0 : config_.formats[0];
  // OpenCV builds its codec list on first use behind a double-checked lock that TSan cannot see
  // (imgcodecs is not instrumented). Produce encodes on the test thread while the source thread
  // decodes, so build the list here, before any source thread exists: its creation orders them.
  std::vector<uint8_t> warm;
  cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)), warm);
}
FakeV4l2Device::~FakeV4l2Device() = default;

uint32_t FakeV4l2Device::Type() const {
  return Multiplanar() ? V4L2_BUF_TYPE_VIDEO_CAPTURE_MPLANE : V4L2_BUF_TYPE_VIDEO_CAPTURE;
}
uint32_t FakeV4l2Device::BytesPerLine() const {
  if (pixfmt_ == V4L2_PIX_FMT_MJPEG) return 0;
  return config_.width * (pixfmt_ == V4L2_PIX_FMT_GREY ? 1 : 2) + config_.row_padding;
}
uint32_t FakeV4l2Device::SizeImage() const {
  if (pixfmt_ == V4L2_PIX_FMT_MJPEG) return config_.width * config_.height * 2 + 4096;
  return BytesPerLine() * config_.height;
}

int FakeV4l2Device::Open(const char* path, int) {
  std::lock_guard<std::mutex> lock(mu_);
  if (path != config_.path || vanished_) return Err(ENOENT);
  if (open_) return Err(EBUSY);
  open_ = true;
  ++opens_;
  return kFd;
}

int FakeV4l2Device::Close(int fd) {
  std::lock_guard<std::mutex> lock(mu_);
  if (fd != kFd || !open_) return Err(EBADF);
  open_ = false;
  streaming_ = false;
  return 0;
}

int FakeV4l2Device::Ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard<std::mutex> lock(mu_);
  if (fd != kFd || !open_) return Err(EBADF);
  if (vanished_) return Err(ENODEV);
  return IoctlLocked(request, arg);
}

int FakeV4l2Device::IoctlLocked(unsigned long request, void* arg) {
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      *c = {};
      std::strcpy(reinterpret_cast<char*>(c->driver), "fake");
      std::strcpy(reinterpret_cast<char*>(c->card), "Fake V4L2 node");
      c->capabilities = config_.caps | V4L2_CAP_DEVICE_CAPS | V4L2_CAP_VIDEO_OUTPUT;
      c->device_caps = config_.caps;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = static_cast<v4l2_fmtdesc*>(arg);
      if (d->type != Type() || d->index >= config_.formats.size()) return Err(EINVAL);
      d->pixelformat = config_.formats[d->index];
      return 0;
    }
    case VIDIOC_S_FMT:
    case VIDIOC_G_FMT:
      return Format(static_cast<v4l2_format*>(arg));
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM:
      return Parm(static_cast<v4l2_streamparm*>(arg), request == VIDIOC_S_PARM);
    case VIDIOC_REQBUFS:
      return Reqbufs(static_cast<v4l2_requestbuffers*>(arg));
    case VIDIOC_QUERYBUF:
      return Querybuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_QBUF:
      return Qbuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_DQBUF:
      return Dqbuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != static_cast<int>(Type())) return Err(EINVAL);
      streaming_ = request == VIDIOC_STREAMON;
      if (!streaming_) {  // every buffer back to the application, unfilled
        for (Buffer& b : bufs_) b.queued = b.done = false;
        queue_.clear();
        done_.clear();
      }
      return 0;
    }
    case VIDIOC_QUERYCTRL:
      return Queryctrl(static_cast<v4l2_queryctrl*>(arg));
    case VIDIOC_S_CTRL:
    case VIDIOC_G_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      auto it = config_.controls.find(c->id);
      if (it == config_.controls.end()) return Err(EINVAL);
      if (request == VIDIOC_G_CTRL) {
        c->value = values_[c->id];
        return 0;
      }
      if (c->value < it->second.first || c->value > it->second.second) return Err(ERANGE);
      values_[c->id] = c->value;
      return 0;
    }
    default:
      return Err(ENOTTY);
  }
}

int FakeV4l2Device::Format(v4l2_format* f) {
  if (f->type != Type()) return Err(EINVAL);
  const bool mp = Multiplanar();
  const uint32_t want = mp ? f->fmt.pix_mp.pixelformat : f->fmt.pix.pixelformat;
  if (!bufs_.empty()) return Err(EBUSY);
  for (uint32_t p : config_.formats)
    if (p == want) pixfmt_ = want;  // else: the driver keeps its current format
  if (mp) {
    auto& m = f->fmt.pix_mp;
    m.width = config_.width;
    m.height = config_.height;
    m.pixelformat = pixfmt_;
    m.field = V4L2_FIELD_NONE;
    m.num_planes = 1;
    m.plane_fmt[0].bytesperline = BytesPerLine();
    m.plane_fmt[0].sizeimage = SizeImage();
  } else {
    auto& p = f->fmt.pix;
    p.width = config_.width;
    p.height = config_.height;
    p.pixelformat = pixfmt_;
    p.field = V4L2_FIELD_NONE;
    p.bytesperline = BytesPerLine();
    p.sizeimage = SizeImage();
  }
  return 0;
}

int FakeV4l2Device::Parm(v4l2_streamparm* p, bool set) {
  if (p->type != Type()) return Err(EINVAL);
  if (!config_.timeperframe) {
    p->parm.capture = {};
    return set ? Err(ENOTTY) : 0;
  }
  if (set) {
    const v4l2_fract t = p->parm.capture.timeperframe;
    if (t.numerator && t.denominator) {
      fps_num_ = t.numerator;
      fps_den_ = t.denominator;
    }
  }
  p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
  p->parm.capture.timeperframe = {fps_num_, fps_den_};
  return 0;
}

int FakeV4l2Device::Reqbufs(v4l2_requestbuffers* r) {
  if (r->type != Type() || r->memory != V4L2_MEMORY_MMAP) return Err(EINVAL);
  if (streaming_ || mapped_ > 0) return Err(EBUSY);
  bufs_.clear();
  queue_.clear();
  done_.clear();
  r->count = std::min(r->count, config_.max_buffers);
  bufs_.resize(r->count);
  for (Buffer& b : bufs_) b.mem.assign(SizeImage() + config_.data_offset, 0);
  return 0;
}

int FakeV4l2Device::Querybuf(v4l2_buffer* b) {
  if (b->type != Type() || b->index >= bufs_.size()) return Err(EINVAL);
  const uint32_t length = static_cast<uint32_t>(bufs_[b->index].mem.size());
  if (Multiplanar()) {
    if (!b->m.planes || b->length < 1) return Err(EINVAL);
    b->m.planes[0].length = length;
    b->m.planes[0].m.mem_offset = b->index * kOffsetStep;
    b->length = 1;
  } else {
    b->length = length;
    b->m.offset = b->index * kOffsetStep;
  }
  return 0;
}

int FakeV4l2Device::Qbuf(v4l2_buffer* b) {
  if (b->type != Type() || b->memory != V4L2_MEMORY_MMAP || b->index >= bufs_.size())
    return Err(EINVAL);
  if (Multiplanar() && (!b->m.planes || b->length < 1)) return Err(EINVAL);
  Buffer& buf = bufs_[b->index];
  if (buf.queued || buf.done) return Err(EINVAL);
  buf.queued = true;
  queue_.push_back(static_cast<int>(b->index));
  return 0;
}

int FakeV4l2Device::Dqbuf(v4l2_buffer* b) {
  if (b->type != Type() || b->memory != V4L2_MEMORY_MMAP) return Err(EINVAL);
  if (Multiplanar() && (!b->m.planes || b->length < 1)) return Err(EINVAL);
  if (done_.empty()) return Err(EAGAIN);  // the node is non-blocking
  const int i = done_.front();
  done_.pop_front();
  Buffer& buf = bufs_[i];
  buf.done = false;
  b->index = i;
  b->sequence = buf.sequence;
  b->flags = buf.flags | config_.timestamp_flags;
  b->timestamp.tv_sec = buf.time_ns / 1'000'000'000;
  b->timestamp.tv_usec = (buf.time_ns % 1'000'000'000) / 1000;
  b->field = V4L2_FIELD_NONE;
  if (Multiplanar()) {
    b->m.planes[0].bytesused = buf.bytesused + config_.data_offset;
    b->m.planes[0].data_offset = config_.data_offset;
    b->length = 1;
  } else {
    b->bytesused = buf.bytesused;
  }
  return 0;
}

int FakeV4l2Device::Queryctrl(v4l2_queryctrl* q) {
  auto it = config_.controls.find(q->id);
  if (it == config_.controls.end()) return Err(EINVAL);
  const uint32_t id = q->id;
  *q = {};
  q->id = id;
  q->type = id == V4L2_CID_EXPOSURE_AUTO ? V4L2_CTRL_TYPE_MENU : V4L2_CTRL_TYPE_INTEGER;
  std::snprintf(reinterpret_cast<char*>(q->name), sizeof q->name, "Fake control %u", id);
  q->minimum = it->second.first;
  q->maximum = it->second.second;
  q->step = 1;
  return 0;
}

void* FakeV4l2Device::Mmap(size_t length, int, int, int fd, off_t offset) {
  std::lock_guard<std::mutex> lock(mu_);
  const size_t i = static_cast<size_t>(offset) / kOffsetStep;
  if (fd != kFd || !open_ || vanished_ || offset % kOffsetStep != 0 || i >= bufs_.size() ||
      length > bufs_[i].mem.size()) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  ++mapped_;
  return bufs_[i].mem.data();
}

int FakeV4l2Device::Munmap(void*, size_t) {
  std::lock_guard<std::mutex> lock(mu_);
  --mapped_;
  return 0;
}

int FakeV4l2Device::Poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mu_);
  if (nfds != 1 || fds[0].fd != kFd) return Err(EINVAL);
  auto ready = [&] { return vanished_ || spurious_ > 0 || !done_.empty() || !streaming_; };
  if (!cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), ready)) {
    fds[0].revents = 0;
    return 0;
  }
  if (vanished_ || !streaming_) {
    fds[0].revents = POLLERR | POLLHUP;
  } else {
    if (done_.empty()) --spurious_;
    fds[0].revents = POLLIN;
  }
  return 1;
}

void FakeV4l2Device::Fill(Buffer& b, const FakeFrame& frame) {
  const uint32_t w = config_.width, h = config_.height, bpl = BytesPerLine();
  uint8_t* base = b.mem.data() + config_.data_offset;
  if (pixfmt_ == V4L2_PIX_FMT_MJPEG) {
    std::vector<uint8_t> jpeg;
    if (frame.corrupt) {
      jpeg.assign(100, 0x5a);
    } else {
      cv::Mat img(static_cast<int>(h), static_cast<int>(w), CV_8UC1);
      for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) img.at<uint8_t>(y, x) = Pixel(x, y, b.sequence);
      cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
    }
    std::memcpy(base, jpeg.data(), std::min<size_t>(jpeg.size(), SizeImage()));
    b.bytesused = static_cast<uint32_t>(jpeg.size());
    return;
  }
  for (uint32_t y = 0; y < h; ++y) {
    uint8_t* row = base + y * bpl;
    for (uint32_t x = 0; x < w; ++x) {
      const uint8_t v = Pixel(x, y, b.sequence);
      if (pixfmt_ == V4L2_PIX_FMT_GREY) {
        row[x] = v;
      } else if (pixfmt_ == V4L2_PIX_FMT_Y16) {  // low byte: bits the 8-bit image drops
        row[2 * x] = static_cast<uint8_t>(x * 37 + y);
        row[2 * x + 1] = v;
      } else {  // YUYV
        row[2 * x] = v;
        row[2 * x + 1] = (x % 2) ? 90 : 160;
      }
    }
  }
  b.bytesused = frame.corrupt ? 1 : SizeImage();
}

bool FakeV4l2Device::Produce(const FakeFrame& frame) {
  std::lock_guard<std::mutex> lock(mu_);
  sequence_ += frame.skip;
  const uint32_t seq = sequence_++;
  if (!streaming_ || vanished_ || queue_.empty()) return false;  // dropped: no buffer
  const int i = queue_.front();
  queue_.pop_front();
  Buffer& b = bufs_[i];
  b.queued = false;
  b.done = true;
  b.sequence = seq;
  b.flags = frame.flags;
  b.time_ns = frame.time_ns >= 0 ? frame.time_ns : 1'000'000'000'000 + int64_t{seq} * 10'000'000;
  Fill(b, frame);
  done_.push_back(i);
  cv_.notify_all();
  return true;
}

void FakeV4l2Device::Vanish() {
  std::lock_guard<std::mutex> lock(mu_);
  vanished_ = true;
  cv_.notify_all();
}

void FakeV4l2Device::Reappear() {  // a new device instance: nothing allocated, not streaming
  std::lock_guard<std::mutex> lock(mu_);
  vanished_ = false;
  streaming_ = false;
  bufs_.clear();
  queue_.clear();
  done_.clear();
}

void FakeV4l2Device::SpuriousWakeups(int n) {
  std::lock_guard<std::mutex> lock(mu_);
  spurious_ += n;
  cv_.notify_all();
}

int FakeV4l2Device::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(queue_.size());
}
bool FakeV4l2Device::streaming() const {
  std::lock_guard<std::mutex> lock(mu_);
  return streaming_;
}
int FakeV4l2Device::opens() const {
  std::lock_guard<std::mutex> lock(mu_);
  return opens_;
}
int FakeV4l2Device::mapped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return mapped_;
}
uint32_t FakeV4l2Device::next_sequence() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sequence_;
}
int32_t FakeV4l2Device::control(uint32_t id) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = values_.find(id);
  return it == values_.end() ? 0 : it->second;
}
double FakeV4l2Device::fps() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<double>(fps_den_) / fps_num_;
}

}  // namespace mct::capture::testing
