// AravisSource: open and configure (aravis_camera.cc), stream into the frame pool, software
// trigger thread, loss and clock bookkeeping (aravis_source.h).
#include "capture/aravis/aravis_source.h"

#include <arv.h>

#include <pthread.h>
#include <sched.h>

#include <cstdio>
#include <cstring>
#include <thread>

#include "capture/aravis/aravis_camera.h"

namespace mct::capture {
namespace {
int64_t PeriodNs(double fps) { return static_cast<int64_t>(1e9 / fps); }
}  // namespace

bool AravisOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  CameraPixels p;
  if (device.empty() == serial.empty()) return fail("give exactly one of device, serial");
  if (!CameraPixelsFromName(pixel_format, &p))
    return fail("pixel_format: '" + pixel_format +
                "' is not supported (Mono8, Mono10, Mono12, Mono16, BayerRG8, BayerGR8, "
                "BayerGB8, BayerBG8, RGB8, BGR8)");
  if (offset_x < 0 || offset_y < 0) return fail("offset_x, offset_y: must be >= 0");
  if (binning < 1 || binning > 16) return fail("binning: must be in [1, 16]");
  if (exposure_us && !(*exposure_us > 0)) return fail("exposure_us: must be > 0");
  if (!(fps > 0 && fps <= 10000)) return fail("fps: must be in (0, 10000] Hz");
  if (trigger_source.empty() || trigger_activation.empty())
    return fail("trigger_source, trigger_activation: must not be empty");
  if (packet_size != 0 && (packet_size < 576 || packet_size > 16384))
    return fail("packet_size: 0 (negotiate) or in [576, 16384] bytes");
  if (packet_delay_ns < 0) return fail("packet_delay_ns: must be >= 0");
  if (stream_buffers < 0 || stream_buffers > 256) return fail("stream_buffers: in [0, 256]");
  return true;
}

struct AravisSource::Impl {
  explicit Impl(AravisSource* s) : self(s) {}
  AravisSource* self;
  AravisCamera cam;  // the open camera (features, stream, control-lost flag)
  std::thread capture;
  std::thread trigger;
  std::atomic<bool> stop{false};
  // Zero-copy ring: ArvBuffer i wraps pool buffer i (created at its first use, kept while the
  // pool lives); held[i] is the lease of buffer i while Aravis fills it.
  std::vector<ArvBuffer*> pool_bufs;
  std::vector<FrameHandle> held;
  std::vector<bool> in_stream;
  int n_in_stream = 0;
  FrameIdTracker ids;
  ClockOffsetEstimator offset;
  uint64_t sequence = 0;  // frames seen, lost ones included (gaps in meta.sequence = drops)
  // Hardware trigger (capture thread): the last buffer's arrival, the next control-channel
  // probe while no buffer comes, the next "waiting for trigger" notice, and whether waiting.
  int64_t last_buffer_ns = 0;
  int64_t next_probe_ns = 0;
  int64_t next_notice_ns = 0;
  bool waiting = false;
  bool started_once = false;  // a later Start is a re-arm
  mutable std::mutex stats_mu;
  AravisStats stats;  // under stats_mu

  void Loop();
  void WatchTrigger(int64_t now);
  void TriggerLoop();
  void TopUp();
  void Handle(ArvBuffer* b, int64_t now);
  void CountLost(uint64_t n, bool incomplete) {
    self->CountLost(n);
    std::lock_guard<std::mutex> lock(stats_mu);
    stats.frames_lost += n;
    (incomplete ? stats.incomplete : stats.id_gaps) += n;
  }
  void DropStream();
  // The calling thread at SCHED_FIFO SourceConfig::rt_priority: under software trigger the
  // trigger threads' wake-up sets when each camera exposes, and the capture thread's when a
  // frame reaches detection; at SCHED_OTHER both wait behind whatever else runs on the cores.
  void MakeRealtime(const char* what) {
    const std::optional<int>& priority = self->config().rt_priority;
    if (!priority) return;
    sched_param sp{};
    sp.sched_priority = *priority;
    if (int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0)
      self->ReportNotice(std::string("cannot make the ") + what + " thread SCHED_FIFO " +
                         std::to_string(*priority) + ": " + std::strerror(e));
  }
  // The camera's time stamp on the host clock (>= the exposure, the offset being the smallest
  // delay seen); under software trigger snapped down to the trigger grid k / fps, which every
  // camera of the process shares, so that a set groups whatever each camera's trigger latency.
  int64_t TriggerTime(int64_t host_ns) const {
    if (self->options_.trigger != AravisTrigger::kSoftware) return host_ns;
    const int64_t period = PeriodNs(self->options_.fps);
    return host_ns / period * period;
  }
};

AravisSource::AravisSource(AravisOptions options)
    : options_(std::move(options)), impl_(std::make_unique<Impl>(this)) {}

AravisSource::~AravisSource() {
  Shutdown();
  impl_->DropStream();
  for (ArvBuffer*& b : impl_->pool_bufs)
    if (b) g_object_unref(b);
  impl_->pool_bufs.clear();
  impl_->held.clear();  // every lease back before the pool goes
}

AravisStats AravisSource::stats() const {
  std::lock_guard<std::mutex> lock(impl_->stats_mu);
  AravisStats s = impl_->stats;
  s.frames_lost += impl_->cam.underruns();
  return s;
}

std::string AravisSource::device_id() const { return impl_->cam.device_id(); }
Result<std::string> AravisSource::ReadString(const std::string& f) {
  return impl_->cam.ReadString(f);
}
Result<double> AravisSource::ReadNumber(const std::string& f) { return impl_->cam.ReadNumber(f); }

Status AravisSource::FireSoftwareTrigger() {
  Status st = impl_->cam.SoftwareTrigger();
  std::lock_guard<std::mutex> lock(impl_->stats_mu);
  (st.ok() ? impl_->stats.triggers : impl_->stats.trigger_errors)++;
  return st;
}

Status AravisSource::OnConfigure(const SourceConfig& config) {
  if (std::string why; !options_.Check(&why))
    return MakeError("camera '" + config.camera_id + "': " + why);
  impl_->DropStream();
  for (ArvBuffer*& b : impl_->pool_bufs)
    if (b) g_object_unref(b);  // the pool was re-allocated: new addresses
  impl_->pool_bufs.assign(pool_.num_buffers(), nullptr);
  impl_->held.clear();
  impl_->held.resize(pool_.num_buffers());
  impl_->in_stream.assign(pool_.num_buffers(), false);
  impl_->cam.Close();
  Status st = impl_->cam.Open(options_, config);
  if (st.ok()) {
    std::lock_guard<std::mutex> lock(impl_->stats_mu);
    impl_->stats.reopens++;
  }
  return st;
}

Status AravisSource::OnStart() {
  Status st = StartBackend();
  if (st.ok()) {
    impl_->started_once = true;
  } else if (impl_->started_once) {
    // A re-arm that failed (camera still gone, or not answering yet): stay in `error`, not
    // `configured`, so that the owner re-arms it again. A first start fails for the caller.
    ReportError(st.error().message);
    return OkStatus();
  }
  return st;
}

Status AravisSource::StartBackend() {
  Impl& m = *impl_;
  if (!m.cam.is_open() || m.cam.lost()) {  // lost mid-run: reopen and reapply every feature
    m.cam.Close();
    if (auto st = m.cam.Open(options_, config()); !st.ok()) return st;
    std::lock_guard<std::mutex> lock(m.stats_mu);
    m.stats.reopens++;
  }
  if (auto st = m.cam.CreateStream(options_, config(), pool_.num_buffers()); !st.ok()) return st;
  m.ids.Reset();
  m.offset.Reset();
  m.last_buffer_ns = m.next_probe_ns = m.next_notice_ns = 0;
  m.waiting = false;
  m.stop = false;
  if (m.cam.zero_copy()) m.TopUp();
  if (auto st = m.cam.StartAcquisition(); !st.ok()) return st;
  m.capture = std::thread([&m] { m.Loop(); });
  if (options_.trigger == AravisTrigger::kSoftware)
    m.trigger = std::thread([&m] { m.TriggerLoop(); });
  return OkStatus();
}

void AravisSource::OnStop() {
  Impl& m = *impl_;
  m.stop = true;
  if (m.trigger.joinable()) m.trigger.join();
  if (m.capture.joinable()) m.capture.join();
  // After an error (stall, lost control, failed trigger) the camera may be gone or a new
  // instance may answer at its address: no AcquisitionStop (GVCP retries would block), and the
  // next Start opens it afresh and reapplies every feature.
  const bool failed = m.cam.lost() || !error_message().empty();
  if (!failed) m.cam.StopAcquisition();
  m.DropStream();
  if (failed) m.cam.Close();
}

// The stream owns the buffers queued in it: destroying it frees those ArvBuffers (never the
// pool memory they wrap) and their leases go back to the pool.
void AravisSource::Impl::DropStream() {
  cam.DestroyStream();
  for (size_t i = 0; i < in_stream.size(); ++i) {
    if (!in_stream[i]) continue;
    in_stream[i] = false;
    pool_bufs[i] = nullptr;
    held[i].Reset();
  }
  n_in_stream = 0;
}

void AravisSource::Impl::TopUp() {
  // Queue every free pool buffer; if Aravis holds none, take one back from the queue (the pool's
  // drop-oldest policy) rather than let the camera's next frame find no buffer.
  while (self->pool_.free_buffers() > 0 || n_in_stream == 0) {
    FrameHandle h = self->pool_.Acquire();
    if (!h) return;
    const int i = h.buffer_index();
    if (!pool_bufs[i])
      pool_bufs[i] = arv_buffer_new_full(
          h.size_bytes(), h.data(), reinterpret_cast<void*>(static_cast<intptr_t>(i)), nullptr);
    held[i] = std::move(h);
    in_stream[i] = true;
    ++n_in_stream;
    cam.Push(pool_bufs[i]);
  }
}

void AravisSource::Impl::Loop() {
  MakeRealtime("capture");
  const std::string lost_why =
      "Aravis device '" + cam.device_id() + "' lost (control-lost: no answer to GVCP heartbeats)";
  for (uint64_t n = 0; !stop.load(std::memory_order_relaxed); ++n) {
    ArvBuffer* b = cam.Pop(20'000);
    if (n % 32 == 0) cam.PollUnderruns();
    if (n == 50)  // the stream thread started long since (its INIT callback: aravis_camera.cc)
      if (int e = cam.stream_rt_error())
        self->ReportNotice("cannot make Aravis's stream thread SCHED_FIFO: " +
                           std::string(std::strerror(e)));
    const int64_t now = MonotonicNowNs();
    if (b) {
      last_buffer_ns = now;
      Handle(b, now);
    }
    if (cam.lost()) self->ReportError(lost_why);
    if (self->options_.trigger == AravisTrigger::kHardware)
      WatchTrigger(now);
    else
      self->CheckStall(now);  // triggered by us or free-running: a silent camera is a fault
    if (cam.zero_copy()) TopUp();
  }
}

// Hardware trigger: no frame is legitimate (the trigger generator is off, the cell idle), so
// frame silence is not a fault. Once per stall period without a buffer the control channel is
// probed: an answer means "waiting for trigger" (status and a notice every 10 s), no answer
// means the camera is gone (error: the owner re-opens it with back-off).
void AravisSource::Impl::WatchTrigger(int64_t now) {
  const int64_t period = self->config().stall_timeout_ns;
  if (period <= 0) return;
  if (last_buffer_ns == 0) last_buffer_ns = now;  // counts from the capture thread's start
  const int64_t silent = now - last_buffer_ns;
  const std::string& line = self->options_.trigger_source;
  auto seconds = [](int64_t ns) {
    char s[32];
    std::snprintf(s, sizeof s, "%.1f s", ns * 1e-9);
    return std::string(s);
  };
  if (silent <= period) {
    if (waiting) {
      waiting = false;
      next_probe_ns = 0;
      self->SetWaiting("", 0);
      self->ReportNotice("trigger on " + line + " back (frames again)");
    }
    return;
  }
  if (now < next_probe_ns) return;
  next_probe_ns = now + period;
  const AravisCamera::ProbeResult probe = cam.Probe();
  if (probe == AravisCamera::ProbeResult::kNoAnswer) {
    self->ReportError("Aravis device '" + cam.device_id() + "' gone: no frame for " +
                      seconds(silent) + " and no answer on its control channel (CCP read)");
    return;
  }
  if (probe == AravisCamera::ProbeResult::kNoPrivilege) {  // rebooted, or our session expired
    self->ReportError("Aravis device '" + cam.device_id() + "': no frame for " + seconds(silent) +
                      " and this host no longer holds its control channel (CCP register 0): "
                      "re-opening it");
    return;
  }
  const std::string why = "waiting for trigger on " + line + ": no frame for " + seconds(silent);
  self->SetWaiting(why, MonotonicNowNs());
  if (!waiting || now >= next_notice_ns) {
    self->ReportNotice(why + " (the camera answers on its control channel)");
    next_notice_ns = now + 10'000'000'000;
  }
  waiting = true;
}

void AravisSource::Impl::Handle(ArvBuffer* b, int64_t now) {
  const bool zero_copy = cam.zero_copy();
  const int i = static_cast<int>(reinterpret_cast<intptr_t>(arv_buffer_get_user_data(b)));
  if (zero_copy) {
    in_stream[i] = false;
    --n_in_stream;
  }
  const ArvBufferStatus status = arv_buffer_get_status(b);
  if (status == ARV_BUFFER_STATUS_ABORTED) {  // flushed at stop: no frame, nothing lost
    if (zero_copy) held[i].Reset();
    return;
  }
  const uint64_t frame_id = arv_buffer_get_frame_id(b);
  const uint64_t gap = ids.Next(frame_id);
  sequence += gap;
  if (gap) CountLost(gap, false);
  const SourceConfig& config = self->config();
  const bool ok = status == ARV_BUFFER_STATUS_SUCCESS &&
                  arv_buffer_get_image_width(b) == config.width &&
                  arv_buffer_get_image_height(b) == config.height;
  const uint64_t seq = sequence++;
  if (!ok) {  // missing packets, timeout, wrong size: a lost frame; the buffer goes back
    CountLost(1, true);
    if (zero_copy) {
      in_stream[i] = true;
      ++n_in_stream;
    }
    cam.Push(b);
    return;
  }
  self->CountCaptured();
  const int64_t camera_ns = static_cast<int64_t>(arv_buffer_get_timestamp(b));
  const int64_t off = offset.Update(camera_ns, now);
  FrameHandle h;
  if (zero_copy) {
    h = std::move(held[i]);  // the pixels are already in the pool buffer
  } else {
    h = self->pool_.Acquire();
    if (h) {
      size_t size = 0;
      const auto* src = static_cast<const uint8_t*>(arv_buffer_get_image_data(b, &size));
      ConvertToMono8(cam.pixels(), src, config.width, config.height, h.data(), h.meta().stride);
      std::lock_guard<std::mutex> lock(stats_mu);
      stats.frames_converted++;
    }
    cam.Push(b);
  }
  if (h) {
    FrameMetadata& meta = h.meta();
    meta.sequence = seq;
    meta.source_frame = static_cast<int64_t>(frame_id);
    meta.trigger_ns = TriggerTime(camera_ns + off);
    self->Deliver(std::move(h));
  }
  std::lock_guard<std::mutex> lock(stats_mu);
  stats.clock_offset_ns = off;
  stats.last_frame_id = frame_id;
  stats.last_camera_ns = camera_ns;
}

void AravisSource::Impl::TriggerLoop() {
  MakeRealtime("trigger");
  const int64_t period = PeriodNs(self->options_.fps);
  int64_t next = (MonotonicNowNs() / period + 1) * period;  // the common grid k * period
  while (!stop.load(std::memory_order_relaxed)) {
    SleepUntilMonotonicNs(next);
    if (stop.load(std::memory_order_relaxed)) break;
    if (auto st = self->FireSoftwareTrigger(); !st.ok()) self->ReportError(st.error().message);
    const int64_t now = MonotonicNowNs();
    next += period;
    if (next <= now) next = (now / period + 1) * period;  // late (slow GVCP): skip, stay on grid
  }
}

}  // namespace mct::capture
