// Simulated cameras and their software trigger (see sim_source.h).
#include "capture/source/sim_source.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

namespace mct::capture {
namespace {

std::chrono::steady_clock::time_point SteadyFromNs(int64_t t_ns) {
  // libstdc++ on Linux: steady_clock is CLOCK_MONOTONIC, so the epochs agree.
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(t_ns));
}

void CopyImage(const cv::Mat& src, const FrameHandle& dst) {
  const FrameMetadata& m = dst.meta();
  const size_t row = static_cast<size_t>(m.width) * BytesPerPixel(m.format);
  if (src.isContinuous() && static_cast<size_t>(m.stride) == row) {
    std::memcpy(dst.data(), src.data, row * m.height);
    return;
  }
  for (int y = 0; y < m.height; ++y) std::memcpy(dst.data() + y * m.stride, src.ptr(y), row);
}

// The calling thread at SCHED_FIFO `priority` (SourceConfig::rt_priority); unset: unchanged.
// "" or why it was refused.
std::string MakeRealtime(const std::optional<int>& priority) {
  if (!priority) return "";
  sched_param sp{};
  sp.sched_priority = *priority;
  const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  return e == 0 ? "" : std::strerror(e);
}

}  // namespace

bool SimCameraOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (preload_frames < 0) return fail("sim camera: preload_frames must be >= 0");
  if (first_frame < 0) return fail("sim camera: first_frame must be >= 0");
  if (delay_ns < 0) return fail("sim camera: delay_ns must be >= 0");
  return true;
}

SimSource::SimSource(const sim::Scene& scene, const sim::Renderer& renderer, int camera_index,
                     SimCameraOptions options, const sim::Renderer* moved)
    : scene_(scene),
      renderer_(renderer),
      camera_index_(camera_index),
      options_(options),
      moved_(moved) {}

SimSource::~SimSource() { Shutdown(); }

int SimSource::SceneFrameFor(uint64_t sequence) const {
  const uint64_t cycle = options_.preload_frames > 0
                             ? static_cast<uint64_t>(options_.preload_frames)
                             : static_cast<uint64_t>(std::max(1, scene_.num_frames));
  return options_.first_frame + static_cast<int>(sequence % cycle);
}

Status SimSource::OnConfigure(const SourceConfig& config) {
  std::string why;
  if (!options_.Check(&why)) return MakeError(why);
  if (camera_index_ < 0 || camera_index_ >= static_cast<int>(scene_.cameras.size()))
    return MakeError("sim camera index " + std::to_string(camera_index_) + " not in the scene");
  const Camera& cam = scene_.cameras[camera_index_].camera;
  if (config.width != cam.width || config.height != cam.height ||
      config.format != PixelFormat::kMono8)
    return MakeError("sim camera '" + cam.id + "': config size " + std::to_string(config.width) +
                     "x" + std::to_string(config.height) + " differs from the scene's " +
                     std::to_string(cam.width) + "x" + std::to_string(cam.height));
  if (static_cast<int>(preloaded_.size()) != options_.preload_frames) {
    preloaded_.clear();
    for (int k = 0; k < options_.preload_frames; ++k) {
      cv::Mat img =
          renderer_.Render(camera_index_, SceneFrameFor(k), options_.time_offset_ns).image;
      preloaded_.push_back(img.isContinuous() ? img : img.clone());
    }
    // Both poses are rendered ahead: the preloaded cycle must not show the old pose after the
    // move (nor the new one before).
    moved_preloaded_.clear();
    for (int k = 0; moved_ && k < options_.preload_frames; ++k) {
      cv::Mat img = moved_->Render(camera_index_, SceneFrameFor(k), options_.time_offset_ns).image;
      moved_preloaded_.push_back(img.isContinuous() ? img : img.clone());
    }
  }
  return OkStatus();
}

Status SimSource::OnStart() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = false;
    pending_ = false;
    delivered_ = 0;
    start_block_ = kNoBlock;
  }
  thread_ = std::thread([this] { Run(); });
  return OkStatus();
}

void SimSource::OnStop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SimSource::Trigger(uint64_t sequence, int64_t t_ns, int64_t scene_offset_ns) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (pending_) {
      CountTriggerOverrun();
      return;
    }
    pending_ = true;
    pending_sequence_ = sequence;
    pending_t_ns_ = t_ns;
    pending_scene_offset_ns_ = scene_offset_ns;
  }
  cv_.notify_one();
}

void SimSource::Run() {
  (void)pthread_setname_np(pthread_self(), ("mct-sim-" + config().camera_id).substr(0, 15).c_str());
  // A camera exposes and sends on its own hardware: at rt_priority its thread stands for that
  // without waiting behind the host's other work (docs/cameras.md, "Real-time threads").
  if (const std::string e = MakeRealtime(config().rt_priority); !e.empty())
    ReportNotice("cannot make the capture thread SCHED_FIFO " +
                 std::to_string(*config().rt_priority) + ": " + e);
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    cv_.wait(lock, [&] { return quit_ || pending_; });
    if (quit_) return;
    const uint64_t seq = pending_sequence_;
    const int64_t t_ns = pending_t_ns_;
    const int64_t scene_offset_ns = pending_scene_offset_ns_;
    pending_ = false;
    if (options_.delay_ns > 0) {  // latency of exposure + transfer; interruptible by Stop
      cv_.wait_until(lock, SteadyFromNs(t_ns + options_.delay_ns), [&] { return quit_; });
      if (quit_) return;
    }
    if (Silent(seq)) continue;
    ++delivered_;
    lock.unlock();
    Capture(seq, t_ns, scene_offset_ns);
    lock.lock();
  }
}

// Fault injection (stop_after_frames / stop_every_frames); under mu_.
bool SimSource::Silent(uint64_t sequence) {
  const int64_t n = options_.stop_after_frames;
  if (n < 0) return false;
  const int64_t p = options_.stop_every_frames;
  if (p <= 0) return delivered_ >= n;
  const int64_t seq = static_cast<int64_t>(sequence);
  const int64_t block = seq < n ? -1 : (seq - n) / p;
  if (start_block_ == kNoBlock) start_block_ = block;
  return block > start_block_;
}

void SimSource::Capture(uint64_t sequence, int64_t t_ns, int64_t scene_offset_ns) {
  CountCaptured();
  FrameHandle frame = pool_.Acquire();
  if (!frame) return;  // counted by the pool (no_free_buffer) or stopping
  const int scene_frame = SceneFrameFor(sequence);
  const bool moved = Moved(sequence);
  if (!preloaded_.empty()) {
    const std::vector<cv::Mat>& images = moved ? moved_preloaded_ : preloaded_;
    CopyImage(images[sequence % images.size()], frame);
  } else {
    const sim::Renderer& r = moved ? *moved_ : renderer_;
    CopyImage(r.Render(camera_index_, scene_frame, scene_offset_ns).image, frame);
  }
  FrameMetadata& m = frame.meta();
  m.sequence = sequence;
  m.trigger_ns = t_ns;
  m.source_frame = scene_frame;
  Deliver(std::move(frame));
}

// ---------------------------------------------------------------------------------------------
bool SimRigOptions::Check(int num_cameras, std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (fps < 0.0) return fail("sim rig: fps must be >= 0 (0 = scene fps)");
  if (preload_frames < 0) return fail("sim rig: preload_frames must be >= 0");
  if (!camera_delay_ns.empty() && static_cast<int>(camera_delay_ns.size()) != num_cameras)
    return fail("sim rig: camera_delay_ns needs one value per camera");
  if (stop_camera >= num_cameras) return fail("sim rig: stop_camera is not a camera of the scene");
  if (move_camera >= num_cameras) return fail("sim rig: move_camera is not a camera of the scene");
  if (move_camera >= 0 &&
      (move_from_trigger < 0 || !std::isfinite(move_mm) || !std::isfinite(move_deg)))
    return fail("sim rig: move_camera needs move_from_trigger >= 0 and a finite move");
  if (trigger == SimTrigger::kSoftware && (!time_offset_ns.empty() || !rate_ppm.empty()))
    return fail("sim rig: time_offset_ns and rate_ppm need trigger freerun");
  if (!time_offset_ns.empty() && static_cast<int>(time_offset_ns.size()) != num_cameras)
    return fail("sim rig: time_offset_ns needs one value per camera");
  if (!rate_ppm.empty() && static_cast<int>(rate_ppm.size()) != num_cameras)
    return fail("sim rig: rate_ppm needs one value per camera");
  if (!rt_priority.empty() && static_cast<int>(rt_priority.size()) != num_cameras)
    return fail("sim rig: rt_priority needs one value per camera");
  for (const int64_t o : time_offset_ns)
    if (o < -1'000'000'000 || o > 1'000'000'000)
      return fail("sim rig: time_offset_ns must be within +-1 s");
  for (const double r : rate_ppm) {
    if (!(r > -1e5 && r < 1e5)) return fail("sim rig: rate_ppm must be within +-1e5");
    if (r != 0.0 && preload_frames > 0)
      return fail("sim rig: rate_ppm needs preload_frames 0 (a drifting camera's frames differ)");
  }
  return pool.Check(why);
}

SimRig::SimRig(sim::Scene scene, SimRigOptions options)
    : scene_(std::move(scene)), options_(std::move(options)) {
  renderer_ = std::make_unique<sim::Renderer>(scene_);
  if (options_.move_camera >= 0 && options_.move_camera < static_cast<int>(scene_.cameras.size())) {
    sim::Scene moved = scene_;
    Rigid3d& p = moved.cameras[options_.move_camera].rig_from_camera;
    // The bump of tests/cli/move_camera.py (the offline scene edit), so both move a camera alike.
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd(options_.move_deg * M_PI / 180.0, Eigen::Vector3d(1, 1, 0).normalized()));
    p = p * Rigid3d(turn, 1e-3 * options_.move_mm * Eigen::Vector3d(1, -1, 1).normalized());
    moved_renderer_ = std::make_unique<sim::Renderer>(moved);  // copies the scene
  }
  for (int k = 0; k < static_cast<int>(scene_.cameras.size()); ++k) {
    SimCameraOptions co;
    co.preload_frames = options_.preload_frames;
    co.first_frame = options_.first_frame;
    if (!options_.camera_delay_ns.empty() && k < static_cast<int>(options_.camera_delay_ns.size()))
      co.delay_ns = options_.camera_delay_ns[k];
    if (k < static_cast<int>(options_.time_offset_ns.size()))
      co.time_offset_ns = options_.time_offset_ns[k];
    if (k == options_.stop_camera) {
      co.stop_after_frames = options_.stop_after_frames;
      co.stop_every_frames = options_.stop_every_frames;
    }
    const sim::Renderer* moved = nullptr;
    if (k == options_.move_camera) {
      co.move_from_trigger = options_.move_from_trigger;
      moved = moved_renderer_.get();
    }
    sources_.push_back(std::make_unique<SimSource>(scene_, *renderer_, k, co, moved));
  }
}

SimRig::~SimRig() {
  (void)Stop();
  sources_.clear();  // before the renderer they borrow
}

Status SimRig::Configure() {
  std::string why;
  if (!options_.Check(num_cameras(), &why)) return MakeError(why);
  if (!(fps() > 0.0)) return MakeError("sim rig: fps must be positive");
  for (auto& s : sources_) {
    const Camera& cam = scene_.cameras[s->camera_index()].camera;
    SourceConfig c;
    c.camera_id = cam.id.empty() ? "cam" + std::to_string(s->camera_index()) : cam.id;
    c.camera_index = s->camera_index();
    c.width = cam.width;
    c.height = cam.height;
    c.pool = options_.pool;
    c.stall_timeout_ns = options_.stall_timeout_ns;
    const size_t k = static_cast<size_t>(&s - sources_.data());
    if (k < options_.rt_priority.size()) c.rt_priority = options_.rt_priority[k];
    if (auto st = s->Configure(c); !st.ok()) return st;
  }
  return OkStatus();
}

Status SimRig::Start() {
  std::lock_guard<std::mutex> lock(mu_);
  if (running_) return MakeError("sim rig: already streaming");
  for (auto& s : sources_)
    if (auto st = s->Start(); !st.ok()) {
      for (auto& t : sources_)
        if (t->state() == SourceState::kStreaming) (void)t->Stop();
      return st;
    }
  quit_ = false;
  sent_ = skipped_ = 0;
  running_ = true;
  // The trigger thread stands for the trigger hardware: the highest of the cameras' priorities.
  std::optional<int> priority;
  for (auto& s : sources_)
    if (s->config().rt_priority && (!priority || *s->config().rt_priority > *priority))
      priority = s->config().rt_priority;
  thread_ = std::thread([this, priority] {
    (void)pthread_setname_np(pthread_self(), "mct-sim-trigger");
    if (const std::string e = MakeRealtime(priority); !e.empty() && !sources_.empty())
      sources_[0]->RigNotice("cannot make the sim trigger thread SCHED_FIFO " +
                             std::to_string(*priority) + ": " + e);
    if (options_.trigger == SimTrigger::kFreerun)
      RunFreeRunning();
    else
      RunTriggers();
  });
  return OkStatus();
}

Status SimRig::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!running_) return MakeError("sim rig: not streaming");
    quit_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> lock(mu_);
  running_ = false;
  for (auto& s : sources_) {
    const SourceState st = s->state();
    if (st == SourceState::kStreaming || st == SourceState::kError) (void)s->Stop();
  }
  return OkStatus();
}

uint64_t SimRig::triggers_sent() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sent_;
}

uint64_t SimRig::triggers_skipped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return skipped_;
}

void SimRig::CheckStalls(int64_t now, int to) {
  sent_ns_.resize(sources_.size());
  for (size_t k = 0; k < sources_.size(); ++k) {
    std::deque<int64_t>& sent = sent_ns_[k];
    const int64_t last = sources_[k]->last_frame_ns();
    while (!sent.empty() && sent.front() <= last) sent.pop_front();  // answered
    // Owed since the oldest unanswered trigger; none owed: silent no longer than since now.
    sources_[k]->CheckStall(now, sent.empty() ? now : sent.front());
    if ((to < 0 || to == static_cast<int>(k)) && sent.size() < 4096) sent.push_back(now);
  }
}

void SimRig::RunTriggers() {
  const int64_t period = static_cast<int64_t>(1e9 / fps() + 0.5);
  int64_t t0 = MonotonicNowNs() + period;
  uint64_t tick = 0, sequence = 0, tick0 = 0;
  if (options_.realtime_grid) {  // t0 = the next multiple of the period on CLOCK_REALTIME
    timespec rt{}, mt{};
    clock_gettime(CLOCK_REALTIME, &rt);
    clock_gettime(CLOCK_MONOTONIC, &mt);
    const int64_t rt_minus_mono =
        (rt.tv_sec - mt.tv_sec) * 1'000'000'000LL + (rt.tv_nsec - mt.tv_nsec);
    tick0 = static_cast<uint64_t>((MonotonicNowNs() + rt_minus_mono) / period + 1);
    t0 = static_cast<int64_t>(tick0) * period - rt_minus_mono;
  }
  std::unique_lock<std::mutex> lock(mu_);
  while (options_.max_triggers < 0 || static_cast<int64_t>(sent_) < options_.max_triggers) {
    const int64_t due = t0 + static_cast<int64_t>(tick) * period;
    if (cv_.wait_until(lock, SteadyFromNs(due), [&] { return quit_; })) return;
    const int64_t now = MonotonicNowNs();
    // Woke more than a period late (overloaded host): skip the missed ticks, keep the grid.
    const uint64_t late = static_cast<uint64_t>((now - due) / period);
    skipped_ += late;
    tick += late;
    // The stamp is the grid instant, as a hardware trigger timer would fire it; host wake-up
    // latency shows in arrival_ns instead.
    const int64_t trigger_ns = t0 + static_cast<int64_t>(tick) * period;
    if (options_.realtime_grid) sequence = tick0 + tick;  // the grid's tick, skips included
    ++tick;
    ++sent_;
    lock.unlock();
    for (auto& s : sources_) s->Trigger(sequence, trigger_ns);  // one common trigger stamp
    ++sequence;
    CheckStalls(now, -1);
    lock.lock();
  }
}

// Free-running: each camera on its own grid (sim_source.h); the thread serves the camera due
// first. A camera whose tick the thread woke more than a period late for skips the missed ticks.
void SimRig::RunFreeRunning() {
  const int n = num_cameras();
  const double period = 1e9 / fps();
  const int64_t t0 = MonotonicNowNs() + static_cast<int64_t>(period);
  std::vector<double> cam_period(n, period);
  std::vector<int64_t> offset(n, 0);
  std::vector<uint64_t> next(n, 0);  // next sequence per camera
  for (int k = 0; k < n; ++k) {
    if (k < static_cast<int>(options_.rate_ppm.size()))
      cam_period[k] = period / (1.0 + options_.rate_ppm[k] * 1e-6);
    if (k < static_cast<int>(options_.time_offset_ns.size()))
      offset[k] = options_.time_offset_ns[k];
  }
  auto due = [&](int k) {
    return t0 + offset[k] + static_cast<int64_t>(std::llround(next[k] * cam_period[k]));
  };
  std::unique_lock<std::mutex> lock(mu_);
  while (options_.max_triggers < 0 || static_cast<int64_t>(sent_) < options_.max_triggers) {
    int k = 0;
    for (int j = 1; j < n; ++j)
      if (due(j) < due(k)) k = j;
    const int64_t t = due(k);
    if (cv_.wait_until(lock, SteadyFromNs(t), [&] { return quit_; })) return;
    const int64_t now = MonotonicNowNs();
    const auto late = static_cast<uint64_t>(std::max(0.0, (now - t) / cam_period[k]));
    skipped_ += late;
    next[k] += late;
    const uint64_t seq = next[k];
    const int64_t stamp = due(k);
    ++next[k];
    // The scene time shown minus the grid time seq / fps: the offset plus the rate's drift.
    const int64_t scene_offset =
        offset[k] + static_cast<int64_t>(std::llround(seq * (cam_period[k] - period)));
    ++sent_;
    lock.unlock();
    sources_[k]->Trigger(seq, stamp, scene_offset);
    CheckStalls(now, k);
    lock.lock();
  }
}

}  // namespace mct::capture
