// Options of the rigid-object tracker (paper eq. 26 per frame set). Pixel quantities are corner
// distances |uv_projected - uv_detected| in raw (distorted) pixels; times in ns.
#pragma once

#include <cstdint>
#include <string>

#include "core/tracking/bump_detector.h"
#include "core/tracking/camera_heal.h"

namespace mct {

// Robust loss applied to the squared corner distance s = |r|^2 (one 2D residual per corner):
// Huber: rho(s) = s if s <= k^2 else 2k sqrt(s) - k^2;  Cauchy: rho(s) = k^2 log(1 + s / k^2);
// kNone: rho(s) = s. k = loss_px.
enum class RobustLoss { kNone, kHuber, kCauchy };

enum class MotionModel { kConstantPose, kConstantVelocity };

struct TrackerOptions {
  RobustLoss loss = RobustLoss::kHuber;
  double loss_px = 2.0;

  // Levenberg-Marquardt.
  int max_iterations = 20;
  // Stop when the step's rotation and translation parts are both below these (1 urad, 1 um:
  // ~1% of the noise-induced sigma of a 5-camera rig), or the relative cost decrease is below
  // function_tolerance (a step with dx^T H dx = 1e-10 cost is ~1e-4 sigma).
  double rotation_tolerance_rad = 1e-6;
  double translation_tolerance_m = 1e-6;
  double function_tolerance = 1e-10;
  // Also stop when the next Gauss-Newton step is below this many standard deviations of the
  // pose (Mahalanobis norm under the covariance); 1e-2 adds 0.005% to the error variance.
  double step_tolerance_sigma = 1e-2;
  // lambda, relative to diag(J^T W J). Small: a warm start is in the quadratic region, where
  // damping only slows convergence (1e-4 left ~0.3% of the first step, often > the tolerance);
  // after a rejected step lambda restarts from >= 1e-4.
  double initial_damping = 1e-6;
  // Trial points within this relative change of the projection Jacobians since the last Jacobian
  // pass ((|w| lever + |v|) / depth) are evaluated with the stored ones (chord pass, ~40% of the
  // cost); the chord solution then differs from the Gauss-Newton one by ~this x sigma (measured:
  // within 0.0104 sigma of the exact minimum vs 0.0100 for full passes, tests/
  // test_tracking_solver.cc). 0 = a Jacobian pass at every trial point.
  double max_jacobian_change = 5e-3;

  // Per-detection (one marker in one camera) outlier rejection after a solve: a detection whose
  // corner RMS exceeds outlier_px AND outlier_ratio x the lower median RMS of all used
  // detections is dropped and the pose re-solved, at most max_outlier_rounds times.
  double outlier_px = 2.5;
  double outlier_ratio = 3.0;
  int max_outlier_rounds = 3;
  // A final pose whose corner RMS exceeds this is not reported (wrong minimum or bad input).
  double max_rms_px = 3.0;

  // Constraints for a pose: distinct markers used (4 corners each, so 1 already gives 8
  // residuals for 6 unknowns).
  int min_markers = 1;

  // Cold start (first sight, after loss, or when the warm start fails): IPPE candidates of the
  // cold_start_detections detections with the highest ambiguity ratio (paper eq. 8) are scored
  // on all corners of all cameras; every candidate whose score is within tau_e x the best one
  // (at most max_refined_candidates) is refined, and the lowest final cost wins.
  int cold_start_detections = 3;
  double tau_e = 2.0;
  int max_refined_candidates = 2;

  // A pose from one camera (every used detection in it) has the two-fold ambiguity of a planar
  // target seen at a distance (paper Sect. III-A): the pose flipped about the line of sight
  // projects almost the same. It is solved too; unless the other minimum's cost is at least
  // this many times the reported one's (paper eq. 9, tau = 2), the set gives no pose
  // (kAmbiguous): neither minimum can be told from the other, and a warm start follows
  // whichever it was in (measured: 48 deg, 55 mm errors published with a 4 deg sigma). A
  // prediction settles it only when extrapolated from an unambiguous pose (2+ cameras, or a
  // ratio above this) and much nearer to one minimum: a
  // prediction from ambiguous poses alone is the wrong branch's own past. 1 = off.
  double min_ambiguity_ratio = 2.0;
  // A run of ambiguous sets is bridged on the prediction (each chosen as above) for at most this
  // long after the last unambiguous pose, and only while every set since it was posed.
  int64_t max_ambiguous_bridge_ns = 500'000'000;

  // State machine: after lost_after_frames consecutive frame sets without a pose, the object is
  // lost (the next pose comes from a cold start).
  int lost_after_frames = 5;

  // Warm-start prediction. Constant velocity extrapolates the last two poses when the gap since
  // the last pose is at most max_prediction_gap_ns; otherwise the last pose is used.
  MotionModel motion_model = MotionModel::kConstantVelocity;
  int64_t max_prediction_gap_ns = 200'000'000;
  // A jump is not a velocity: when the accepted pose is farther from the constant-velocity
  // prediction than velocity_restart_factor times the motion that prediction extrapolated, and
  // beyond the floors below (rotation or translation), the object did not move on as it had
  // (re-acquired elsewhere, a teleport): the last two poses' difference would extrapolate the
  // jump once more into the next frame, whose markers the detection threads then search where
  // they are not (docs/benchmarks.md, scale-out "set phases"). The velocity restarts from this
  // pose instead (the next prediction is this pose; the one after uses the two poses from here).
  // Below the floors (noise, a hand's acceleration over one period) the velocity is kept.
  // 0: off, the default: with 2, TrackingRobust.AmbiguousSingleCameraPoseIsNotPublished failed in
  // the clang (ASan) build, 5 wrong poses bridged after a restart on a single camera's flip
  // ambiguity (the zero-velocity prediction after a restart leads the bridge astray); the
  // 32-camera p99 target is met without it (docs/benchmarks.md, scale-out "set phases").
  double velocity_restart_factor = 0.0;
  double velocity_restart_min_deg = 2.0;
  double velocity_restart_min_m = 0.005;
  // Cameras not exposed at the frame set's time (free-running cameras, skews of milliseconds):
  // when the caller gives each camera's offset from the set's time, each corner is moved by the
  // image motion the constant-velocity model predicts over that offset (the set's time minus
  // the camera's), so every camera's corners show the object at the set's time. Needs a
  // velocity (two poses within max_prediction_gap_ns, tracking); otherwise corners stay as
  // detected.
  bool skew_compensation = true;

  // PredictMarkerCorners: a marker is predicted visible when the cosine between its face normal
  // and the direction to the camera exceeds prediction_min_facing_cos and all its corners are
  // at least prediction_margin_px inside the image (negative: allowed that far outside).
  double prediction_min_facing_cos = 0.0;
  double prediction_margin_px = 3.0;

  // Bumped-camera detection and exclusion (MultiObjectTracker; bump_detector.h).
  BumpDetectorOptions bump_detector;
  // Re-solve a suspect camera's rig_from_camera from recent frame sets and use it again once
  // confirmed (camera_heal.h). Off: a suspect camera stays excluded until it clears by itself.
  // The tracker only collects the evidence; the caller runs the re-solve (the daemon off its
  // tracking thread, daemon/camera_healer.h) and applies it (MultiObjectTracker::Heal).
  bool auto_heal = false;
  CameraHealOptions heal;

  bool Check(std::string* why = nullptr) const;
};

}  // namespace mct
