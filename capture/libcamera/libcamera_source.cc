// libcamera backend (see libcamera_source.h): manager, configuration, buffers, the completion
// hand-off and the conversion thread.
#include "capture/libcamera/libcamera_source.h"

#include <sys/mman.h>

#include <cmath>
#include <cstring>
#include <map>

#include <libcamera/libcamera.h>

#include "capture/v4l2/v4l2_convert.h"
#include "capture/v4l2/v4l2_source.h"

namespace mct::capture {
namespace {

namespace lc = libcamera;

// libcamera allows one CameraManager per process (a second one is fatal): every source shares
// it; it stops when the last user lets go.
Result<std::shared_ptr<lc::CameraManager>> SharedManager() {
  static std::mutex mu;
  static std::weak_ptr<lc::CameraManager> weak;
  std::lock_guard<std::mutex> lock(mu);
  if (auto m = weak.lock()) return m;
  std::shared_ptr<lc::CameraManager> m(new lc::CameraManager, [](lc::CameraManager* p) {
    p->stop();
    delete p;
  });
  if (const int r = m->start(); r < 0)
    return MakeError(std::string("libcamera: CameraManager::start failed: ") + std::strerror(-r));
  weak = m;
  return m;
}

std::string JoinIds(const std::vector<std::string>& ids) {
  std::string s;
  for (const auto& id : ids) s += (s.empty() ? "" : ", ") + id;
  return s.empty() ? "none" : s;
}

std::optional<V4l2Format> FormatOf(const std::string& name) {
  if (name == "R8") return V4l2Format::kGrey;
  if (name == "YUYV") return V4l2Format::kYuyv;
  if (name == "MJPEG") return V4l2Format::kMjpeg;
  return std::nullopt;
}

}  // namespace

bool LibcameraOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (camera.empty()) return fail("libcamera: camera id is empty");
  if (!FormatOf(format)) return fail("libcamera: format '" + format + "' is not R8, YUYV or MJPEG");
  if (buffers < 2 || buffers > 32) return fail("libcamera: buffers must be in [2, 32]");
  if (!std::isfinite(fps) || fps < 0) return fail("libcamera: fps must be >= 0");
  if (exposure_us && !(*exposure_us > 0)) return fail("libcamera: exposure_us must be > 0");
  if (gain && !(*gain >= 1.0)) return fail("libcamera: gain must be >= 1");
  return true;
}

Result<std::vector<std::string>> ListLibcameraCameras() {
  auto m = SharedManager();
  if (!m.ok()) return m.error();
  std::vector<std::string> ids;
  for (const auto& c : (*m)->cameras()) ids.push_back(c->id());
  return ids;
}

LibcameraSource::LibcameraSource(LibcameraOptions options) : options_(std::move(options)) {}

LibcameraSource::~LibcameraSource() {
  Shutdown();
  Teardown();
}

Error LibcameraSource::Fail(const std::string& what) const {
  return MakeError("camera '" + config().camera_id + "': libcamera camera '" + options_.camera +
                   "': " + what);
}

// Checks that the camera has control `ctrl` and that `value` is in its range.
template <typename T>
static std::string CheckControl(const lc::ControlInfoMap& info, const lc::Control<T>& ctrl,
                                const std::string& what, T value) {
  const auto it = info.find(&ctrl);
  if (it == info.end()) return "has no control " + ctrl.name() + " (for " + what + ")";
  // A range of another type (or none) cannot be compared; the camera checks the value then.
  if (it->second.min().type() != lc::details::control_type<T>::value ||
      it->second.max().type() != lc::details::control_type<T>::value)
    return "";
  const T lo = it->second.min().template get<T>(), hi = it->second.max().template get<T>();
  if (value < lo || value > hi)
    return what + " is out of range: control " + ctrl.name() + " takes " + std::to_string(lo) +
           ".." + std::to_string(hi);
  return "";
}

Status LibcameraSource::OnConfigure(const SourceConfig& config) {
  Teardown();
  reopen_.store(false);
  if (std::string why; !options_.Check(&why)) return Fail(why);
  return Setup(config);
}

Status LibcameraSource::Setup(const SourceConfig& config) {
  auto m = SharedManager();
  if (!m.ok()) return Fail(m.error().message);
  manager_ = *m;
  camera_ = manager_->get(options_.camera);
  if (!camera_) {
    std::vector<std::string> ids;
    for (const auto& c : manager_->cameras()) ids.push_back(c->id());
    return Fail("not found (available cameras: " + JoinIds(ids) + ")");
  }
  if (camera_->acquire() < 0) return Fail("cannot acquire it (in use by another process?)");
  acquired_ = true;
  const lc::StreamRole role =
      options_.role == LibcameraRole::kRaw ? lc::StreamRole::Raw : lc::StreamRole::Viewfinder;
  std::unique_ptr<lc::CameraConfiguration> cfg = camera_->generateConfiguration({role});
  if (!cfg || cfg->empty()) return Fail("offers no configuration for the requested stream role");
  lc::StreamConfiguration& sc = cfg->at(0);
  const lc::PixelFormat want = lc::PixelFormat::fromString(options_.format);
  const lc::Size size(config.width, config.height);
  sc.pixelFormat = want;
  sc.size = size;
  sc.bufferCount = options_.buffers;
  const std::string asked = sc.toString();
  if (cfg->validate() == lc::CameraConfiguration::Invalid)
    return Fail("configuration " + asked + " is invalid");
  if (sc.pixelFormat != want || sc.size != size)
    return Fail("does not offer " + asked + " (it adjusted it to " + sc.toString() + ")");
  if (camera_->configure(cfg.get()) < 0) return Fail("configure(" + sc.toString() + ") failed");
  stream_ = sc.stream();
  stride_ = sc.stride;
  const lc::ControlInfoMap& info = camera_->controls();
  std::string bad;
  if (options_.exposure_us)
    bad = CheckControl<int32_t>(info, lc::controls::ExposureTime, "exposure_us",
                                static_cast<int32_t>(std::lround(*options_.exposure_us)));
  if (bad.empty() && options_.gain)
    bad = CheckControl<float>(info, lc::controls::AnalogueGain, "gain",
                              static_cast<float>(*options_.gain));
  if (!bad.empty()) return Fail(bad);
  return MapBuffers();
}

Status LibcameraSource::MapBuffers() {
  allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
  if (allocator_->allocate(stream_) < 0) return Fail("cannot allocate frame buffers");
  const auto& buffers = allocator_->buffers(stream_);
  // dma-buf fds may be shared between buffers: map each fd once, over all its planes.
  std::map<int, size_t> extent;
  for (const auto& b : buffers) {
    const lc::FrameBuffer::Plane& p = b->planes()[0];
    size_t& e = extent[p.fd.get()];
    e = std::max<size_t>(e, size_t{p.offset} + p.length);
  }
  std::map<int, const uint8_t*> base;
  for (const auto& [fd, length] : extent) {
    void* a = ::mmap(nullptr, length, PROT_READ, MAP_SHARED, fd, 0);
    if (a == MAP_FAILED)
      return Fail(std::string("mmap of a frame buffer failed: ") + std::strerror(errno));
    maps_.push_back({a, length});
    base[fd] = static_cast<const uint8_t*>(a);
  }
  for (size_t i = 0; i < buffers.size(); ++i) {
    const lc::FrameBuffer::Plane& p = buffers[i]->planes()[0];
    planes_.push_back(base[p.fd.get()] + p.offset);
    plane_length_.push_back(p.length);
    std::unique_ptr<lc::Request> r = camera_->createRequest(i);
    if (!r || r->addBuffer(stream_, buffers[i].get()) < 0)
      return Fail("cannot create request " + std::to_string(i));
    requests_.push_back(std::move(r));
  }
  ready_.reserve(requests_.size());
  return OkStatus();
}

void LibcameraSource::Teardown() {
  requests_.clear();
  for (const Map& m : maps_) ::munmap(m.addr, m.length);
  maps_.clear();
  planes_.clear();
  plane_length_.clear();
  if (allocator_ && stream_) allocator_->free(stream_);
  allocator_.reset();
  stream_ = nullptr;
  if (camera_ && acquired_) camera_->release();
  acquired_ = false;
  camera_.reset();
  manager_.reset();
}

Status LibcameraSource::OnStart() {
  if (reopen_.load() || !camera_) {  // disconnected during the last run: get it again
    Teardown();
    if (auto st = Setup(config()); !st.ok()) return st;
    reopen_.store(false);
  }
  lc::ControlList controls(camera_->controls());
  if (options_.exposure_us) {
    controls.set(lc::controls::AeEnable, false);
    controls.set(lc::controls::ExposureTime,
                 static_cast<int32_t>(std::lround(*options_.exposure_us)));
  }
  if (options_.gain) controls.set(lc::controls::AnalogueGain, static_cast<float>(*options_.gain));
  if (options_.fps > 0) {
    const int64_t us = std::llround(1e6 / options_.fps);
    const int64_t limits[2] = {us, us};
    controls.set(lc::controls::FrameDurationLimits, lc::Span<const int64_t, 2>(limits));
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    ready_.clear();
    quit_ = false;
  }
  noted_clock_ = false;
  camera_->requestCompleted.connect(this, &LibcameraSource::OnRequestCompleted);
  camera_->disconnected.connect(this, &LibcameraSource::OnDisconnected);
  thread_ = std::thread(&LibcameraSource::Run, this);
  if (camera_->start(&controls) < 0) return Fail("start failed");
  for (auto& r : requests_) {
    r->reuse(lc::Request::ReuseBuffers);  // those of the last run completed or were cancelled
    if (camera_->queueRequest(r.get()) < 0) return Fail("queueRequest failed");
  }
  return OkStatus();
}

void LibcameraSource::OnStop() {
  if (camera_) camera_->stop();  // pending requests complete as cancelled, synchronously
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (camera_) {
    camera_->requestCompleted.disconnect(this);
    camera_->disconnected.disconnect(this);
  }
}

void LibcameraSource::OnRequestCompleted(lc::Request* request) {
  if (request->status() == lc::Request::RequestCancelled) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (ready_.size() < ready_.capacity()) ready_.push_back(request);  // never more: one each
  }
  cv_.notify_one();
}

void LibcameraSource::OnDisconnected() {
  reopen_.store(true);
  ReportError("disconnected");
}

void LibcameraSource::Run() {
  std::vector<lc::Request*> batch;
  batch.reserve(requests_.size());
  FrameSequence sequence;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return quit_ || !ready_.empty(); });
      if (quit_) return;
      batch.swap(ready_);  // both keep their capacity: no allocation
    }
    for (lc::Request* r : batch) {
      HandleRequest(r, &sequence);
      r->reuse(lc::Request::ReuseBuffers);
      if (camera_->queueRequest(r) < 0 && state() == SourceState::kStreaming)
        ReportError("queueRequest failed");
    }
    batch.clear();
  }
}

void LibcameraSource::HandleRequest(lc::Request* r, FrameSequence* sequence) {
  const lc::FrameBuffer* fb = r->findBuffer(stream_);
  if (!fb) return;
  const lc::FrameMetadata& md = fb->metadata();
  if (md.status == lc::FrameMetadata::FrameCancelled) return;
  CountCaptured();
  const FrameSequence::Step step = sequence->Next(md.sequence);
  lost_.fetch_add(step.lost, std::memory_order_relaxed);
  CountLost(step.lost);  // SourceCounters::frames_lost (status, stop summary)
  if (md.status == lc::FrameMetadata::FrameError) {
    const bool first = error_frames_.fetch_add(1, std::memory_order_relaxed) == 0;
    ReportSkippedFrame(first ? "frames with FrameError are skipped" : std::string());
    return;
  }
  int64_t t = static_cast<int64_t>(r->metadata()
                                       .get(lc::controls::SensorTimestamp)
                                       .value_or(static_cast<int64_t>(md.timestamp)));
  const int64_t now = MonotonicNowNs();
  if (std::abs(now - t) > 1'000'000'000) {  // not CLOCK_MONOTONIC (see the header)
    t = now;
    if (!noted_clock_) {
      noted_clock_ = true;
      ReportNotice("sensor timestamps are not CLOCK_MONOTONIC; using the host's arrival time");
    }
  }
  FrameHandle h = pool_.Acquire();
  if (!h) return;
  const size_t cookie = static_cast<size_t>(r->cookie());
  const size_t used = md.planes().empty()
                          ? plane_length_[cookie]
                          : std::min<size_t>(md.planes()[0].bytesused, plane_length_[cookie]);
  cv::Mat img = h.image();
  std::string why;
  if (!ConvertV4l2ToGrey(*FormatOf(options_.format), planes_[cookie], used, stride_, img, &why)) {
    ReportSkippedFrame(why);
    return;
  }
  h.meta().sequence = step.sequence;
  h.meta().trigger_ns = t;
  h.meta().source_frame = md.sequence;
  Deliver(std::move(h));
}

}  // namespace mct::capture
