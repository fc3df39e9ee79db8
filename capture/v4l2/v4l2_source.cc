// V4L2 backend: device setup (capabilities, format, rate, buffers) and the capture loop. The
// controls are in v4l2_controls.cc, the pixel conversions in v4l2_convert.cc.
#include "capture/v4l2/v4l2_source.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "capture/v4l2/v4l2_buffer_arg.h"

namespace mct::capture {
namespace {

constexpr int kMinGrantedBuffers = 2;  // fewer cannot stream without a gap per frame

}  // namespace

const char* V4l2FormatName(V4l2Format format) {
  switch (format) {
    case V4l2Format::kGrey:
      return "GREY";
    case V4l2Format::kY16:
      return "Y16";
    case V4l2Format::kYuyv:
      return "YUYV";
    case V4l2Format::kMjpeg:
      return "MJPEG";
  }
  return "?";
}

std::optional<V4l2Format> V4l2FormatFromName(std::string_view name) {
  for (V4l2Format f : {V4l2Format::kGrey, V4l2Format::kY16, V4l2Format::kYuyv, V4l2Format::kMjpeg})
    if (name == V4l2FormatName(f)) return f;
  return std::nullopt;
}

uint32_t V4l2FourCc(V4l2Format format) {
  switch (format) {
    case V4l2Format::kGrey:
      return V4L2_PIX_FMT_GREY;
    case V4l2Format::kY16:
      return V4L2_PIX_FMT_Y16;
    case V4l2Format::kYuyv:
      return V4L2_PIX_FMT_YUYV;
    case V4l2Format::kMjpeg:
      return V4L2_PIX_FMT_MJPEG;
  }
  return 0;
}

const char* V4l2TimestampSourceName(V4l2TimestampSource s) {
  static const char* kNames[] = {"unknown", "eof", "soe", "host"};
  return kNames[static_cast<int>(s)];
}

bool V4l2Options::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (device.empty()) return fail("v4l2: device is empty");
  if (buffers < 4 || buffers > 32) return fail("v4l2: buffers must be in [4, 32]");
  if (!std::isfinite(fps) || fps < 0) return fail("v4l2: fps must be >= 0");
  if (exposure_us && !(*exposure_us > 0)) return fail("v4l2: exposure_us must be > 0");
  if (poll_timeout_ms < 1 || poll_timeout_ms > 1000)
    return fail("v4l2: poll_timeout_ms must be in [1, 1000]");
  return true;
}

V4l2Source::V4l2Source(V4l2Options options, std::shared_ptr<V4l2Device> device)
    : options_(std::move(options)), dev_(std::move(device)) {}

V4l2Source::~V4l2Source() {
  Shutdown();
  Teardown();
}

V4l2Stats V4l2Source::stats() const {
  V4l2Stats s;
  s.frames_lost = lost_.load(std::memory_order_relaxed);
  s.sequence_gaps = gaps_.load(std::memory_order_relaxed);
  s.error_buffers = error_bufs_.load(std::memory_order_relaxed);
  s.bad_payload = bad_.load(std::memory_order_relaxed);
  s.timestamp_regressions = regressions_.load(std::memory_order_relaxed);
  return s;
}

Error V4l2Source::Fail(const std::string& what) const {
  return MakeError("camera '" + config().camera_id + "': " + options_.device + ": " + what);
}

Error V4l2Source::Errno(const std::string& call) const {
  const int e = errno;
  std::string what = call + " failed: " + std::strerror(e);
  if (e == EBUSY) what += " (another program is using the device?)";
  return Fail(what);
}

int V4l2Source::Xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = dev_->Ioctl(fd_, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

Status V4l2Source::OnConfigure(const SourceConfig& config) {
  Teardown();
  reopen_ = false;
  for (auto* c : {&lost_, &gaps_, &error_bufs_, &bad_, &regressions_}) c->store(0);
  ts_source_.store(V4l2TimestampSource::kUnknown);
  if (std::string why; !options_.Check(&why)) return Fail(why);
  return OpenAndSetup(config);
}

Status V4l2Source::OpenAndSetup(const SourceConfig& config) {
  fd_ = dev_->Open(options_.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) return Fail(std::string("cannot open: ") + std::strerror(errno));
  Status st = CheckCapabilities();
  if (st.ok()) st = SetFormat(config);
  if (st.ok()) st = SetFrameRate();
  if (st.ok()) st = SetControls();
  if (st.ok()) st = MapBuffers();
  if (!st.ok()) Teardown();
  return st;
}

Status V4l2Source::CheckCapabilities() {
  v4l2_capability cap{};
  if (Xioctl(VIDIOC_QUERYCAP, &cap) < 0) {
    if (errno == ENOTTY) return Fail("is not a V4L2 device (VIDIOC_QUERYCAP: not supported)");
    return Errno("VIDIOC_QUERYCAP");
  }
  // capabilities spans every node of the physical device; device_caps is this node's.
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%08x", caps);
  const std::string who = std::string("driver '") + reinterpret_cast<const char*>(cap.driver) +
                          "', card '" + reinterpret_cast<const char*>(cap.card) +
                          "', capabilities " + hex;
  if (caps & V4L2_CAP_VIDEO_CAPTURE) {
    mplane_ = false;
  } else if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) {
    mplane_ = true;
  } else {
    return Fail("is not a video capture device (" + who + ")");
  }
  if (!(caps & V4L2_CAP_STREAMING))
    return Fail("does not support streaming I/O, V4L2_CAP_STREAMING (" + who + ")");
  buf_type_ = mplane_ ? V4L2_BUF_TYPE_VIDEO_CAPTURE_MPLANE : V4L2_BUF_TYPE_VIDEO_CAPTURE;
  return OkStatus();
}

namespace {

std::string FourCcName(uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xff);
    if (c != ' ') s += (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

}  // namespace

Status V4l2Source::SetFormat(const SourceConfig& config) {
  const uint32_t want = V4l2FourCc(options_.format);
  v4l2_format f{};
  f.type = buf_type_;
  if (mplane_) {
    f.fmt.pix_mp.width = config.width;
    f.fmt.pix_mp.height = config.height;
    f.fmt.pix_mp.pixelformat = want;
    f.fmt.pix_mp.field = V4L2_FIELD_NONE;
    f.fmt.pix_mp.num_planes = 1;
  } else {
    f.fmt.pix.width = config.width;
    f.fmt.pix.height = config.height;
    f.fmt.pix.pixelformat = want;
    f.fmt.pix.field = V4L2_FIELD_NONE;
  }
  if (Xioctl(VIDIOC_S_FMT, &f) < 0) return Errno("VIDIOC_S_FMT");
  const uint32_t got = mplane_ ? f.fmt.pix_mp.pixelformat : f.fmt.pix.pixelformat;
  const uint32_t w = mplane_ ? f.fmt.pix_mp.width : f.fmt.pix.width;
  const uint32_t h = mplane_ ? f.fmt.pix_mp.height : f.fmt.pix.height;
  if (got != want) {
    std::string offered;
    v4l2_fmtdesc d{};
    d.type = buf_type_;
    for (d.index = 0; d.index < 64 && Xioctl(VIDIOC_ENUM_FMT, &d) == 0; ++d.index)
      offered += (offered.empty() ? "" : ", ") + FourCcName(d.pixelformat);
    return Fail(std::string("does not offer pixel format ") + V4l2FormatName(options_.format) +
                " (it offers: " + (offered.empty() ? "none listed" : offered) + ")");
  }
  if (w != static_cast<uint32_t>(config.width) || h != static_cast<uint32_t>(config.height))
    return Fail("does not offer " + std::to_string(config.width) + "x" +
                std::to_string(config.height) + " in " + V4l2FormatName(options_.format) +
                " (the driver chose " + std::to_string(w) + "x" + std::to_string(h) + ")");
  if (mplane_ && f.fmt.pix_mp.num_planes != 1)
    return Fail("the driver uses " + std::to_string(f.fmt.pix_mp.num_planes) + " planes for " +
                V4l2FormatName(options_.format) + " (1 expected)");
  bytesperline_ = mplane_ ? f.fmt.pix_mp.plane_fmt[0].bytesperline : f.fmt.pix.bytesperline;
  sizeimage_ = mplane_ ? f.fmt.pix_mp.plane_fmt[0].sizeimage : f.fmt.pix.sizeimage;
  return OkStatus();
}

Status V4l2Source::MapBuffers() {
  v4l2_requestbuffers r{};
  r.count = options_.buffers;
  r.type = buf_type_;
  r.memory = V4L2_MEMORY_MMAP;
  if (Xioctl(VIDIOC_REQBUFS, &r) < 0) return Errno("VIDIOC_REQBUFS");
  if (r.count < static_cast<uint32_t>(kMinGrantedBuffers))
    return Fail("the driver granted " + std::to_string(r.count) + " MMAP buffers (asked for " +
                std::to_string(options_.buffers) + ")");
  maps_.resize(r.count);  // unmapped entries (addr null) are skipped by Teardown
  for (uint32_t i = 0; i < r.count; ++i) {
    V4l2BufferArg a(buf_type_, mplane_, i);
    if (Xioctl(VIDIOC_QUERYBUF, &a.b) < 0) return Errno("VIDIOC_QUERYBUF");
    const size_t length = mplane_ ? a.planes[0].length : a.b.length;
    const off_t offset = mplane_ ? a.planes[0].m.mem_offset : a.b.m.offset;
    void* p = dev_->Mmap(length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, offset);
    if (p == MAP_FAILED) return Errno("mmap of buffer " + std::to_string(i));
    maps_[i] = {p, length};
  }
  return OkStatus();
}

void V4l2Source::Teardown() {
  if (fd_ < 0) return;
  for (const Mapping& m : maps_)
    if (m.addr) dev_->Munmap(m.addr, m.length);
  if (!maps_.empty()) {
    v4l2_requestbuffers r{};
    r.count = 0;
    r.type = buf_type_;
    r.memory = V4L2_MEMORY_MMAP;
    (void)Xioctl(VIDIOC_REQBUFS, &r);  // frees the driver's buffers; fails if the node vanished
  }
  maps_.clear();
  dev_->Close(fd_);
  fd_ = -1;
}

Status V4l2Source::QueueBuffer(uint32_t index) {
  V4l2BufferArg a(buf_type_, mplane_, index);
  if (Xioctl(VIDIOC_QBUF, &a.b) < 0) return Errno("VIDIOC_QBUF");
  return OkStatus();
}

Status V4l2Source::OnStart() {
  if (reopen_ || fd_ < 0) {  // the node vanished during the last run: open it again
    Teardown();
    if (auto st = OpenAndSetup(config()); !st.ok()) return st;
    reopen_ = false;
  }
  for (uint32_t i = 0; i < maps_.size(); ++i)
    if (auto st = QueueBuffer(i); !st.ok()) return st;
  int type = static_cast<int>(buf_type_);
  if (Xioctl(VIDIOC_STREAMON, &type) < 0) return Errno("VIDIOC_STREAMON");
  sequence_.Reset();
  last_ts_ = 0;
  noted_clock_ = false;
  quit_.store(false);
  thread_ = std::thread(&V4l2Source::Run, this);
  return OkStatus();
}

void V4l2Source::OnStop() {
  quit_.store(true);
  if (thread_.joinable()) thread_.join();
  if (fd_ < 0) return;
  int type = static_cast<int>(buf_type_);
  (void)Xioctl(VIDIOC_STREAMOFF, &type);  // returns every buffer to the dequeued state
}

void V4l2Source::Run() {
  while (!quit_.load(std::memory_order_relaxed)) {
    pollfd p{fd_, POLLIN, 0};
    const int r = dev_->Poll(&p, 1, options_.poll_timeout_ms);
    if (r < 0 && errno != EINTR) {
      reopen_ = true;
      ReportError(options_.device + ": poll failed: " + std::strerror(errno));
      return;
    }
    if (r > 0) {
      bool any = false;
      Dequeued d = Dequeued::kEmpty;
      while (!quit_.load(std::memory_order_relaxed) && (d = DequeueOne()) == Dequeued::kFrame)
        any = true;
      if (d == Dequeued::kFault) return;
      // POLLERR with nothing to dequeue: the driver stopped (unplugged or streaming ended).
      if (!any && (p.revents & (POLLERR | POLLHUP | POLLNVAL))) {
        reopen_ = true;
        ReportError(options_.device + ": the device reports an error on poll (unplugged?)");
        return;
      }
    }
    if (CheckStall(MonotonicNowNs())) return;
  }
}

}  // namespace mct::capture
