#include "daemon/camera_health.h"

#include <spdlog/spdlog.h>

#include "core/base/clock.h"

namespace mct::daemon {
namespace {

int8_t StateCode(CameraHealthState s) {
  switch (s) {
    case CameraHealthState::kWarmingUp:
      return mctrack::camera_health_t::WARMING_UP;
    case CameraHealthState::kOk:
      return mctrack::camera_health_t::OK;
    case CameraHealthState::kSuspect:
      return mctrack::camera_health_t::SUSPECT;
  }
  return mctrack::camera_health_t::WARMING_UP;
}

}  // namespace

void CameraHealthReporter::Reset(const RigSnapshot& rig) {
  const size_t n = rig.calibration.cameras.size();
  last_state_.assign(n, CameraHealthState::kWarmingUp);
  last_publish_ns_ = 0;
  mctrack::camera_health_t& m = message_;
  m.calibration_id = rig.calibration_id;
  m.num_cameras = static_cast<int16_t>(n);
  m.camera_ids.resize(n);
  for (size_t c = 0; c < n; ++c) m.camera_ids[c] = rig.calibration.cameras[c].camera.id;
  m.state.assign(n, mctrack::camera_health_t::WARMING_UP);
  m.baseline_px.assign(n, 0.0f);
  m.current_px.assign(n, 0.0f);
  m.cusum.assign(n, 0.0f);
  m.suspect_since_utime.assign(n, 0);
  m.alarms.assign(n, 0);
  m.message.reserve(256);
  std::lock_guard<std::mutex> lock(mu_);
  status_text_.clear();
}

void CameraHealthReporter::AppendSentence(const BumpDetector& d, int c, int64_t t_ns,
                                          std::string* out) const {
  const CameraHealth& h = d.health(c);
  if (!out->empty()) out->append("; ");
  const double for_s = (t_ns - h.suspect_since_ns) * 1e-9;
  fmt::format_to(std::back_inserter(*out),
                 "{} appears to have moved: {:.1f} px above its baseline for {:.{}f} s",
                 message_.camera_ids[c], h.current_px - h.baseline_px, for_s, for_s < 10 ? 1 : 0);
}

void CameraHealthReporter::Observe(const BumpDetector& d, int64_t t_ns, const HealProgress& heal) {
  heal_ = heal;
  const int n = std::min<int>(d.num_cameras(), static_cast<int>(last_state_.size()));
  if (n == 0) return;
  bool changed = false;
  for (int c = 0; c < n; ++c) {
    const CameraHealth& h = d.health(c);
    if (h.state == last_state_[c]) continue;
    changed = true;
    const std::string& id = message_.camera_ids[c];
    if (h.state == CameraHealthState::kSuspect) {
      spdlog::warn(
          "{} appears to have moved: {:.1f} px above its baseline of {:.2f} px for {:.1f} s; "
          "left out of the poses until it is back within its baseline for {:.0f} s",
          id, h.current_px - h.baseline_px, h.baseline_px, (t_ns - h.suspect_since_ns) * 1e-9,
          d.options().clear_after_s);
    } else if (last_state_[c] == CameraHealthState::kSuspect) {
      spdlog::info(
          "{} no longer appears moved: back within its baseline of {:.2f} px for {:.0f} s; "
          "it is used in the poses again",
          id, h.baseline_px, d.options().clear_after_s);
    }
    last_state_[c] = h.state;
  }
  if (changed || publish_now_ || t_ns - last_publish_ns_ >= 1'000'000'000) Publish(d, t_ns);
  publish_now_ = false;
}

void CameraHealthReporter::Healed(int c) {
  if (c < 0 || c >= static_cast<int>(last_state_.size())) return;
  last_state_[c] = CameraHealthState::kOk;
  publish_now_ = true;
}

void CameraHealthReporter::Publish(const BumpDetector& d, int64_t t_ns) {
  last_publish_ns_ = t_ns;
  mctrack::camera_health_t& m = message_;
  m.utime = MonotonicToUnixUs(MonotonicNowNs());
  m.message.clear();
  const int n = std::min<int>(d.num_cameras(), m.num_cameras);
  for (int c = 0; c < n; ++c) {
    const CameraHealth& h = d.health(c);
    m.state[c] = StateCode(h.state);
    m.baseline_px[c] = static_cast<float>(h.baseline_px);
    m.current_px[c] = static_cast<float>(h.current_px);
    m.cusum[c] = static_cast<float>(h.cusum);
    m.suspect_since_utime[c] =
        h.state == CameraHealthState::kSuspect ? MonotonicToUnixUs(h.suspect_since_ns) : 0;
    m.alarms[c] = static_cast<int32_t>(h.alarms);
    if (h.state == CameraHealthState::kSuspect) AppendSentence(d, c, t_ns, &m.message);
  }
  if (heal_.camera >= 0 && heal_.camera < n && !m.message.empty()) {
    const std::string& id = m.camera_ids[heal_.camera];
    if (heal_.solving)
      fmt::format_to(std::back_inserter(m.message), "; {} healing: re-solving from {} frame sets",
                     id, heal_.of);
    else
      fmt::format_to(std::back_inserter(m.message), "; {} healing: {} of {} frame sets", id,
                     heal_.sets, heal_.of);
  }
  publisher_->PublishCameraHealth(m);
  std::lock_guard<std::mutex> lock(mu_);
  status_text_.assign(m.message);
}

std::string CameraHealthReporter::StatusText() const {
  std::lock_guard<std::mutex> lock(mu_);
  return status_text_;
}

}  // namespace mct::daemon
