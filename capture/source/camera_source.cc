// Lifecycle state machine shared by every camera backend (see camera_source.h).
#include "capture/source/camera_source.h"

#include <algorithm>

namespace mct::capture {

std::string_view SourceStateName(SourceState state) {
  switch (state) {
    case SourceState::kClosed:
      return "closed";
    case SourceState::kConfigured:
      return "configured";
    case SourceState::kStreaming:
      return "streaming";
    case SourceState::kStopping:
      return "stopping";
    case SourceState::kError:
      return "error";
  }
  return "?";
}

bool SourceConfig::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (camera_id.empty()) return fail("source config: camera_id is empty");
  if (camera_index < 0) return fail("source config: camera_index must be >= 0");
  if (width <= 0 || height <= 0) return fail("source config: width and height must be positive");
  return pool.Check(why);
}

namespace {
Error Illegal(const SourceConfig& c, std::string_view op, SourceState s) {
  return MakeError("camera '" + c.camera_id + "': cannot " + std::string(op) + " in state " +
                   std::string(SourceStateName(s)));
}
}  // namespace

Status CameraSource::Configure(const SourceConfig& config) {
  std::lock_guard<std::mutex> lock(control_mu_);
  const SourceState s = state();
  if (s != SourceState::kClosed && s != SourceState::kConfigured)
    return Illegal(config_, "configure", s);
  std::string why;
  if (!config.Check(&why)) return MakeError(why);
  FrameMetadata tmpl;
  tmpl.camera_id = config.camera_id;
  tmpl.camera_index = config.camera_index;
  tmpl.width = config.width;
  tmpl.height = config.height;
  tmpl.format = config.format;
  if (auto st = pool_.Allocate(config.pool, tmpl); !st.ok())
    return MakeError("camera '" + config.camera_id + "': " + st.error().message);
  config_ = config;
  if (auto st = OnConfigure(config_); !st.ok()) {
    state_.store(SourceState::kClosed, std::memory_order_release);
    return st;
  }
  state_.store(SourceState::kConfigured, std::memory_order_release);
  return OkStatus();
}

Status CameraSource::Start() {
  std::lock_guard<std::mutex> lock(control_mu_);
  const SourceState s = state();
  if (s != SourceState::kConfigured) return Illegal(config_, "start", s);
  pool_.Restart();
  {
    std::lock_guard<std::mutex> elock(error_mu_);
    error_message_.clear();
  }
  SetWaiting("", 0);
  last_frame_ns_.store(MonotonicNowNs(), std::memory_order_relaxed);
  // Streaming before OnStart so that the backend's first frames are accepted.
  state_.store(SourceState::kStreaming, std::memory_order_release);
  if (auto st = OnStart(); !st.ok()) {
    pool_.Stop();
    OnStop();
    state_.store(SourceState::kConfigured, std::memory_order_release);
    return st;
  }
  // The watchdog counts from the backend's start: opening a camera may take a while.
  last_frame_ns_.store(MonotonicNowNs(), std::memory_order_relaxed);
  return OkStatus();
}

void CameraSource::StopLocked(SourceState final_state) {
  state_.store(SourceState::kStopping, std::memory_order_release);
  SetWaiting("", 0);
  pool_.Stop();  // wakes the consumer and a producer blocked on the pool
  OnStop();
  state_.store(final_state, std::memory_order_release);
}

Status CameraSource::Stop() {
  std::lock_guard<std::mutex> lock(control_mu_);
  const SourceState s = state();
  if (s != SourceState::kStreaming && s != SourceState::kError) return Illegal(config_, "stop", s);
  StopLocked(SourceState::kConfigured);
  return OkStatus();
}

Status CameraSource::Close() {
  std::lock_guard<std::mutex> lock(control_mu_);
  const SourceState s = state();
  if (s == SourceState::kStreaming || s == SourceState::kError) {
    StopLocked(SourceState::kClosed);
    return OkStatus();
  }
  if (s != SourceState::kConfigured) return Illegal(config_, "close", s);
  state_.store(SourceState::kClosed, std::memory_order_release);
  return OkStatus();
}

void CameraSource::Shutdown() {
  if (state() != SourceState::kClosed) (void)Close();
}

std::string CameraSource::error_message() const {
  std::lock_guard<std::mutex> lock(error_mu_);
  return error_message_;
}

SourceCounters CameraSource::counters() const {
  SourceCounters c;
  c.frames_captured = captured_.load(std::memory_order_relaxed);
  c.trigger_overruns = overruns_.load(std::memory_order_relaxed);
  c.frames_skipped = skipped_.load(std::memory_order_relaxed);
  c.frames_lost = lost_.load(std::memory_order_relaxed);
  c.pool = pool_.counters();
  return c;
}

void CameraSource::ReportError(const std::string& why) {
  SourceState expected = SourceState::kStreaming;
  {
    std::lock_guard<std::mutex> lock(error_mu_);
    if (!state_.compare_exchange_strong(expected, SourceState::kError)) return;
    error_message_ = "camera '" + config_.camera_id + "': " + why;
    waiting_.clear();
    waiting_ns_.store(0, std::memory_order_relaxed);
  }
  pool_.Stop();  // a consumer blocked in Pop() wakes up and sees state() == error
}

void CameraSource::ReportSkippedFrame(const std::string& notice) {
  skipped_.fetch_add(1, std::memory_order_relaxed);
  if (!notice.empty()) ReportNotice(notice);
}

void CameraSource::ReportNotice(const std::string& notice) {
  std::lock_guard<std::mutex> lock(error_mu_);
  if (notices_.size() < kMaxNotices)
    notices_.push_back("camera '" + config_.camera_id + "': " + notice);
}

void CameraSource::SetWaiting(const std::string& why, int64_t now_ns) {
  std::lock_guard<std::mutex> lock(error_mu_);  // ReportError's state change holds it too
  if (!why.empty() && state() != SourceState::kStreaming) return;
  waiting_ = why;
  waiting_ns_.store(why.empty() ? 0 : now_ns, std::memory_order_relaxed);
}

std::string CameraSource::waiting() const {
  std::lock_guard<std::mutex> lock(error_mu_);
  return waiting_;
}

std::vector<std::string> CameraSource::TakeNotices() {
  std::lock_guard<std::mutex> lock(error_mu_);
  std::vector<std::string> out;
  out.swap(notices_);
  return out;
}

void CameraSource::Deliver(FrameHandle frame) {
  if (!frame) return;
  const int64_t now = MonotonicNowNs();
  frame.meta().arrival_ns = now;
  last_frame_ns_.store(now, std::memory_order_relaxed);
  pool_.Push(std::move(frame));
}

bool CameraSource::CheckStall(int64_t now_ns) {
  return CheckStall(now_ns, last_frame_ns_.load(std::memory_order_relaxed));
}

bool CameraSource::CheckStall(int64_t now_ns, int64_t owed_since_ns) {
  const SourceState s = state();
  if (s == SourceState::kError) return true;
  if (s != SourceState::kStreaming || config_.stall_timeout_ns <= 0) return false;
  const int64_t silent =
      now_ns - std::max(owed_since_ns, last_frame_ns_.load(std::memory_order_relaxed));
  if (silent <= config_.stall_timeout_ns) return false;
  ReportError("no frame for " + std::to_string(silent / 1'000'000) + " ms (stall timeout " +
              std::to_string(config_.stall_timeout_ns / 1'000'000) + " ms)");
  return state() == SourceState::kError;
}

}  // namespace mct::capture
