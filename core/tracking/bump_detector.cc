// BumpDetector: warm-up baseline, CUSUM, hysteresis (see bump_detector.h for the policy).
#include "core/tracking/bump_detector.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace mct {

const char* CameraHealthStateName(CameraHealthState state) {
  switch (state) {
    case CameraHealthState::kWarmingUp:
      return "warming-up";
    case CameraHealthState::kOk:
      return "ok";
    case CameraHealthState::kSuspect:
      return "suspect";
  }
  return "?";
}

bool BumpDetectorOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (warmup_samples < 1) return fail("bump_detector.warmup_samples must be >= 1");
  if (!(drift >= 0.0) || !std::isfinite(drift)) return fail("bump_detector.drift must be >= 0");
  if (!positive(threshold)) return fail("bump_detector.threshold must be positive");
  if (!positive(max_increment)) return fail("bump_detector.max_increment must be positive");
  if (!(clear_after_s >= 0.0) || !std::isfinite(clear_after_s))
    return fail("bump_detector.clear_after_s must be >= 0");
  if (!positive(min_baseline_px)) return fail("bump_detector.min_baseline_px must be positive");
  if (!positive(max_baseline_px) || max_baseline_px < min_baseline_px)
    return fail("bump_detector.max_baseline_px must be >= min_baseline_px");
  if (!positive(baseline_time_s)) return fail("bump_detector.baseline_time_s must be positive");
  if (!positive(current_time_s)) return fail("bump_detector.current_time_s must be positive");
  return true;
}

BumpDetector::BumpDetector(int num_cameras, const BumpDetectorOptions& options)
    : options_(options),
      cameras_(num_cameras),
      warmup_(num_cameras),
      rise_ns_(num_cameras, 0),
      good_since_ns_(num_cameras, kNoTime) {
  assert(options.Check());
  for (auto& w : warmup_) w.reserve(options.warmup_samples);
}

void BumpDetector::EndWarmup(int c) {
  std::vector<double>& w = warmup_[c];
  const auto mid = w.begin() + (w.size() - 1) / 2;  // lower median
  std::nth_element(w.begin(), mid, w.end());
  CameraHealth& h = cameras_[c];
  h.baseline_px = std::min(*mid, options_.max_baseline_px);
  h.state = CameraHealthState::kOk;
  h.cusum = 0.0;
}

void BumpDetector::EndSet() {
  int worst = -1;
  for (int c = 0; c < num_cameras(); ++c) {
    const CameraHealth& h = cameras_[c];
    if (h.state == CameraHealthState::kOk && h.cusum >= options_.threshold &&
        (worst < 0 ||
         h.last_px - h.baseline_px > cameras_[worst].last_px - cameras_[worst].baseline_px))
      worst = c;
  }
  if (worst < 0) return;
  for (int c = 0; c < num_cameras(); ++c) {
    CameraHealth& h = cameras_[c];
    if (c != worst) {
      if (h.state == CameraHealthState::kOk) h.cusum = 0.0;
      continue;
    }
    h.state = CameraHealthState::kSuspect;
    h.suspect_since_ns = rise_ns_[c];
    ++h.alarms;
    good_since_ns_[c] = kNoTime;
  }
}

void BumpDetector::Readmit(int c) {
  CameraHealth& h = cameras_[c];
  if (h.state != CameraHealthState::kSuspect) return;
  h.state = CameraHealthState::kOk;
  h.cusum = 0.0;
  h.suspect_since_ns = 0;
  good_since_ns_[c] = kNoTime;
}

void BumpDetector::Update(int c, double e, int64_t t_ns) {
  if (!std::isfinite(e)) return;
  CameraHealth& h = cameras_[c];
  // Fractions of the time constants elapsed since the last sample (<= 1 s counted: a long gap,
  // the object out of view, is not information about the camera).
  const double dt_s = h.samples > 0 ? std::clamp((t_ns - h.last_sample_ns) * 1e-9, 0.0, 1.0) : 1.0;
  h.current_px = h.samples == 0 ? e
                                : h.current_px + (1.0 - std::exp(-dt_s / options_.current_time_s)) *
                                                     (e - h.current_px);
  h.last_px = e;
  h.last_sample_ns = t_ns;
  ++h.samples;
  if (h.state == CameraHealthState::kWarmingUp) {
    warmup_[c].push_back(e);
    if (static_cast<int>(warmup_[c].size()) >= options_.warmup_samples) EndWarmup(c);
    return;
  }
  const double z = (e - h.baseline_px) / std::max(h.baseline_px, options_.min_baseline_px);
  const bool within = z < options_.drift;
  h.excess = z;
  const double before = h.cusum;
  h.cusum = std::max(0.0, h.cusum + std::min(z - options_.drift, options_.max_increment));
  if (before == 0.0 && h.cusum > 0.0) rise_ns_[c] = t_ns;
  if (h.state == CameraHealthState::kOk) {
    if (h.cusum == 0.0) {
      const double a = 1.0 - std::exp(-dt_s / options_.baseline_time_s);
      h.baseline_px = std::min(h.baseline_px + a * (e - h.baseline_px), options_.max_baseline_px);
    }
    return;
  }
  // Suspect: clears after clear_after_s of samples all within the allowance.
  if (!within) {
    good_since_ns_[c] = kNoTime;
    return;
  }
  if (good_since_ns_[c] == kNoTime) good_since_ns_[c] = t_ns;
  if ((t_ns - good_since_ns_[c]) * 1e-9 >= options_.clear_after_s) {
    h.state = CameraHealthState::kOk;
    h.cusum = 0.0;
    h.suspect_since_ns = 0;
  }
}

}  // namespace mct
