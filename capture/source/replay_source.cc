// Replay of a layout-A recording through the CameraSource interface (see replay_source.h).
#include "capture/source/replay_source.h"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "capture/imageio/image_io.h"

namespace mct::capture {

bool ReplayOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(fps > 0.0)) return fail("replay: fps must be positive");
  if (max_preload_bytes < 0) return fail("replay: max_preload_bytes must be >= 0");
  return pool.Check(why);
}

ReplaySource::ReplaySource(const ImageFolder& folder, const ReplayTimeline& timeline,
                           int camera_position, const ReplayOptions& options)
    : folder_(folder), timeline_(timeline), position_(camera_position), options_(options) {}

ReplaySource::~ReplaySource() { Shutdown(); }

Status ReplaySource::LoadImage(size_t frame_pos, cv::Mat* image) const {
  const ImageFolderCamera& cam = folder_.cameras[position_];
  const auto it = cam.frames.find(timeline_.frame_numbers[frame_pos]);
  if (it == cam.frames.end()) {
    *image = cv::Mat();
    return OkStatus();
  }
  auto decoded = imageio::ReadImageGray(it->second);
  if (!decoded.ok()) return decoded.error();
  *image = std::move(decoded.value());
  if (image->cols != cam.camera.width || image->rows != cam.camera.height)
    return MakeError(it->second + ": image is " + std::to_string(image->cols) + "x" +
                     std::to_string(image->rows) + ", calib.xml says " +
                     std::to_string(cam.camera.width) + "x" + std::to_string(cam.camera.height));
  return OkStatus();
}

bool ReplaySource::LoadOrSkip(size_t frame_pos, cv::Mat* image) {
  if (unusable_[frame_pos]) {
    ReportSkippedFrame("");
    return false;
  }
  if (auto st = LoadImage(frame_pos, image); !st.ok()) {
    unusable_[frame_pos] = 1;
    ReportSkippedFrame(st.error().message + "; frame skipped");
    return false;
  }
  return true;
}

Status ReplaySource::OnConfigure(const SourceConfig& config) {
  const Camera& cam = folder_.cameras[position_].camera;
  if (config.width != cam.width || config.height != cam.height)
    return MakeError("replay camera '" + cam.id + "': config size differs from calib.xml");
  preloaded_.clear();
  unusable_.assign(timeline_.frame_numbers.size(), 0);
  if (!options_.preload) return OkStatus();
  preloaded_.resize(timeline_.frame_numbers.size());
  for (size_t i = 0; i < preloaded_.size(); ++i)
    if (!LoadOrSkip(i, &preloaded_[i])) preloaded_[i] = cv::Mat();
  return OkStatus();
}

Status ReplaySource::OnStart() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = false;
  }
  finished_.store(false, std::memory_order_release);
  start_ns_ = requested_start_ns_ != 0 ? requested_start_ns_ : MonotonicNowNs();
  requested_start_ns_ = 0;
  thread_ = std::thread([this] { Run(); });
  return OkStatus();
}

void ReplaySource::OnStop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool ReplaySource::WaitUntil(int64_t host_ns) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto due = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(host_ns));
  return !cv_.wait_until(lock, due, [&] { return quit_; });
}

void ReplaySource::Run() {
  const size_t n = timeline_.frame_numbers.size();
  cv::Mat decoded;
  uint64_t sequence = 0;
  for (int64_t loop = 0;; ++loop) {
    bool any_usable = false;
    for (size_t i = 0; i < n; ++i) {
      const cv::Mat* image = &decoded;
      if (options_.preload) {
        image = &preloaded_[i];
        if (unusable_[i]) {
          ReportSkippedFrame("");
          continue;
        }
      } else if (!LoadOrSkip(i, &decoded)) {
        continue;
      }
      if (image->empty()) continue;  // this camera has no image for this frame number
      any_usable = true;
      const int64_t trigger_ns = timeline_.t_ns[i] + loop * timeline_.loop_span_ns;
      if (options_.pacing == ReplayPacing::kRealTime &&
          !WaitUntil(start_ns_ + (trigger_ns - timeline_.t_ns[0])))
        return;
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (quit_) return;
      }
      CountCaptured();
      FrameHandle frame = pool_.Acquire();  // blocks in kAsFastAsPossible
      if (!frame) {
        if (pool_.stopped()) return;
        continue;  // no free buffer (kRealTime): counted by the pool
      }
      const FrameMetadata& m = frame.meta();
      for (int y = 0; y < m.height; ++y)
        std::memcpy(frame.data() + y * m.stride, image->ptr(y), static_cast<size_t>(m.width));
      frame.meta().sequence = sequence++;
      frame.meta().trigger_ns = trigger_ns;
      frame.meta().source_frame = timeline_.frame_numbers[i];
      Deliver(std::move(frame));
    }
    if (!any_usable && std::find(unusable_.begin(), unusable_.end(), 1) != unusable_.end()) {
      ReportError("no usable image in " + folder_.root +
                  " for this camera (see the skipped frames)");
      return;
    }
    if (!options_.loop) break;
  }
  finished_.store(true, std::memory_order_release);
  pool_.Stop();  // end of stream: the consumer drains, then Pop returns empty
}

// ---------------------------------------------------------------------------------------------
Result<std::unique_ptr<ReplaySession>> ReplaySession::Open(const std::string& dir,
                                                           const ReplayOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError(why);
  auto folder = ReadImageFolder(dir);
  if (!folder.ok()) return folder.error();
  std::unique_ptr<ReplaySession> s(new ReplaySession());
  s->folder_ = std::move(folder.value());
  s->options_ = options;
  s->options_.pool.policy = options.pacing == ReplayPacing::kAsFastAsPossible
                                ? DropPolicy::kBlockProducer
                                : DropPolicy::kDropOldest;
  ReplayTimeline& tl = s->timeline_;
  tl.frame_numbers = s->folder_.frame_numbers;
  if (tl.frame_numbers.empty()) return MakeError(dir + ": no frames <n>.png in any camera folder");
  const int64_t period_fps = static_cast<int64_t>(1e9 / options.fps + 0.5);
  for (const int64_t f : tl.frame_numbers) {
    if (s->folder_.t_ns.empty()) {
      tl.t_ns.push_back((f - tl.frame_numbers.front()) * period_fps);
      continue;
    }
    const auto it = s->folder_.t_ns.find(f);
    if (it == s->folder_.t_ns.end())
      return MakeError(dir + "/timestamps.csv: no timestamp for frame " + std::to_string(f));
    if (!tl.t_ns.empty() && it->second <= tl.t_ns.back())
      return MakeError(dir +
                       "/timestamps.csv: timestamps must increase with the frame number "
                       "(frame " +
                       std::to_string(f) + ")");
    tl.t_ns.push_back(it->second);
  }
  const int64_t span = tl.t_ns.back() - tl.t_ns.front();
  const int64_t count = static_cast<int64_t>(tl.t_ns.size());
  tl.loop_span_ns = span + (count > 1 ? span / (count - 1) : period_fps);
  for (int k = 0; k < static_cast<int>(s->folder_.cameras.size()); ++k)
    s->sources_.push_back(std::make_unique<ReplaySource>(s->folder_, s->timeline_, k, s->options_));
  return s;
}

ReplaySession::~ReplaySession() { sources_.clear(); }

Status ReplaySession::Configure() {
  if (options_.preload) {
    int64_t bytes = 0;
    for (const auto& c : folder_.cameras)
      bytes += static_cast<int64_t>(c.frames.size()) * c.camera.width * c.camera.height;
    if (bytes > options_.max_preload_bytes)
      return MakeError("replay: preloading " + folder_.root + " needs " +
                       std::to_string(bytes >> 20) + " MiB, more than max_preload_bytes (" +
                       std::to_string(options_.max_preload_bytes >> 20) + " MiB)");
  }
  for (auto& s : sources_) {
    const Camera& cam = folder_.cameras[s->camera_position()].camera;
    SourceConfig c;
    c.camera_id = cam.id;
    c.camera_index = s->camera_position();
    c.width = cam.width;
    c.height = cam.height;
    c.pool = options_.pool;
    c.stall_timeout_ns = 0;  // replay has its own end-of-stream; no watchdog
    if (auto st = s->Configure(c); !st.ok()) return st;
  }
  return OkStatus();
}

Status ReplaySession::Start() {
  // A little in the future so that every camera's first frame is due at the same instant.
  const int64_t start = MonotonicNowNs() + 5'000'000;
  for (auto& s : sources_) {
    s->set_start_ns(start);
    if (auto st = s->Start(); !st.ok()) {
      (void)Stop();
      return st;
    }
  }
  return OkStatus();
}

Status ReplaySession::Stop() {
  for (auto& s : sources_) {
    const SourceState st = s->state();
    if (st == SourceState::kStreaming || st == SourceState::kError) (void)s->Stop();
  }
  return OkStatus();
}

bool ReplaySession::finished() const {
  if (options_.loop) return false;
  for (const auto& s : sources_)
    if (!s->finished()) return false;
  return true;
}

}  // namespace mct::capture
