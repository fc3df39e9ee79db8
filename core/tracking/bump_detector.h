// Bumped-camera detection: per camera, a change detector on its corner residual under the pose
// solved from the OTHER cameras (ObjectTracker::AppendLeaveOneOut). A camera that moved after
// calibration sees every marker displaced by about f x (move / distance) px, while its residual
// under a pose it did not take part in stays at the corner noise otherwise; the camera's own
// residual under the fused pose would hide part of that (the fused pose leans towards it).
//
// Per camera and frame set (a "sample"): e = the lower median over the camera's detections of
// their corner RMS (px) under the leave-one-out pose; a single bad detection does not move it.
// Warm-up: the first warmup_samples samples; baseline b = their median (at most
// max_baseline_px, so a camera that had already moved when the warm-up ran still raises an
// alarm). Then the normalised excess z = (e - b) / max(b, min_baseline_px) drives a one-sided
// CUSUM S = max(0, S + min(z - drift, max_increment)); S >= threshold raises the alarm.
// max_increment bounds what one frame set can add, so a burst of bad frames (occlusion, a
// wrong detection in every marker of one image) cannot raise it alone: it takes at least
// threshold / max_increment samples, all far above the baseline.
//
// Attribution: a moved camera also biases the leave-one-out pose of every other camera (it is in
// their "others"), so their residuals rise too, less. Update() only accumulates; EndSet() then
// makes at most one camera suspect per set, the one with the largest normalised excess among
// those at the threshold, and resets the others' CUSUM: their excess was the suspect's doing
// (from the next set on it is excluded from their poses too). A second moved camera is found a
// few sets later, once its own residual stands out again.
//
// Policy (hysteresis): a suspect camera is excluded from the fused solve by the caller, and its
// residual keeps being measured (then under the pose of the others, exactly). It clears only
// after clear_after_s of samples that all lie within (1 + drift) baselines; one sample above
// restarts that wait. While a camera is not suspect and S = 0 the baseline follows its samples
// slowly (time constant baseline_time_s >> the time to an alarm), so that slow changes of the
// imaging (light, the object's working volume) do not add up while a bump still does.
// Without >= 2 other cameras seeing the object in a set there is no sample (no verdict).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mct {

struct BumpDetectorOptions {
  bool enabled = true;
  int warmup_samples = 300;      // 5 s at 60 Hz of sets in which the camera got a verdict
  double drift = 1.0;            // CUSUM allowance, in baselines above the baseline
  double threshold = 20.0;       // CUSUM alarm level (in baselines)
  double max_increment = 5.0;    // at most this per sample: >= threshold / max_increment samples
  double clear_after_s = 3.0;    // a suspect camera clears after this long within the allowance
  double min_baseline_px = 0.1;  // floor of the normalising scale (sub-0.1 px: model errors rule)
  // A warm-up median above this is taken for a camera moved before the warm-up: the tracker's
  // own max_rms_px (a pose worse than that is not reported). 1.5 px raised a false alarm on the
  // real webcam recording caliscope-4cam, whose baselines are 0.9-2.9 px (docs/benchmarks.md).
  double max_baseline_px = 3.0;
  double baseline_time_s = 60.0;  // time constant of the baseline's slow tracking
  double current_time_s = 0.25;   // time constant of the reported current residual
  bool Check(std::string* why = nullptr) const;
};

enum class CameraHealthState { kWarmingUp, kOk, kSuspect };
const char* CameraHealthStateName(CameraHealthState state);

// One camera's detector state (units px, ns; times are the frame sets' t_ns).
struct CameraHealth {
  CameraHealthState state = CameraHealthState::kWarmingUp;
  double baseline_px = 0.0;      // 0 while warming up
  double current_px = 0.0;       // EWMA of the samples (current_time_s)
  double last_px = 0.0;          // the last sample
  double cusum = 0.0;            // S, in baselines
  double excess = 0.0;           // z of the last sample
  int64_t suspect_since_ns = 0;  // suspect: the estimated change point (S last left 0)
  int64_t last_sample_ns = 0;
  uint64_t samples = 0;
  uint64_t alarms = 0;  // times the camera became suspect
};

class BumpDetector {
 public:
  BumpDetector() = default;
  // Requires options.Check(). Allocates the per-camera state and warm-up buffers once.
  BumpDetector(int num_cameras, const BumpDetectorOptions& options);

  // One sample of camera c at t_ns (non-decreasing per camera). No heap allocation.
  void Update(int camera, double residual_px, int64_t t_ns);
  // After the set's Update() calls: raises at most one alarm (see Attribution above).
  void EndSet();
  bool suspect(int camera) const { return cameras_[camera].state == CameraHealthState::kSuspect; }
  // A suspect camera healed (its pose re-solved, camera_heal.h): ok again at once, CUSUM 0, the
  // baseline kept, so that a heal that did not hold raises a new alarm.
  void Readmit(int camera);
  const CameraHealth& health(int camera) const { return cameras_[camera]; }
  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  const BumpDetectorOptions& options() const { return options_; }

 private:
  void EndWarmup(int camera);

  BumpDetectorOptions options_;
  std::vector<CameraHealth> cameras_;
  std::vector<std::vector<double>> warmup_;  // per camera, capacity warmup_samples
  std::vector<int64_t> rise_ns_;             // per camera: when S last left 0
  std::vector<int64_t> good_since_ns_;       // suspect: first sample of the current good run
  static constexpr int64_t kNoTime = INT64_MIN;
};

}  // namespace mct
