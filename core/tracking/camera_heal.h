// Auto-heal of a bumped camera (issue 11, item 3): re-solve ONE camera's rig_from_camera from
// frame sets in which the object poses were solved without it (the bump detector excluded it,
// bump_detector.h), everything else fixed: the other cameras define the rig frame, so the healed
// calibration stays in the installed world frame, also when the moved camera is the reference.
//
// The problem is PnP over many frame sets: each detection's corners, placed in the rig frame by
// its object's pose from the others (rig_from_object * object_from_marker * corner), seen by the
// camera at the unknown camera_from_rig. It is the tracker's own 6-DoF problem with the roles
// swapped (pose_solver.h: one camera at the identity, "object" = the rig), solved by the same
// robust LM from the calibrated pose (a bump is millimetres), one round of outlier rejection.
//
// Validation: the healed pose is checked on LATER frame sets than it was fitted on; it is taken
// only if there the lower median of the per-detection corner RMS is back at the camera's baseline
// (at most accept_ratio x max(baseline, min_baseline_px)) and below what the calibrated pose
// gives. A refusal says why (too few frame sets, no convergence, a bad fit, a move too large to
// be a bump, not confirmed on the later sets).
#pragma once

#include <array>
#include <span>
#include <string>

#include <Eigen/Core>

#include "core/geometry/calibration.h"

namespace mct {

struct CameraHealOptions {
  // Frame sets fitted: 2 s at 60 Hz. The object's slow motion makes the others' pose errors
  // correlated over a second: on the 4-camera synthetic rig of test_tracking_bump 60 sets left
  // up to 1.15 mm / 0.07 deg, 120 sets 0.64 mm / 0.04 deg, 240 sets 0.47 mm / 0.03 deg.
  int fit_sets = 120;
  int validation_sets = 30;      // later frame sets the healed pose must explain
  int min_detections = 20;       // of the fit, after outlier rejection
  double accept_ratio = 2.0;     // validation RMS <= this x max(baseline, min_baseline_px)
  double min_baseline_px = 0.1;  // as BumpDetectorOptions::min_baseline_px
  double max_move_m = 0.1;       // a re-solve further away than this is not a bump: refused
  double max_turn_deg = 10.0;
  double outlier_px = 2.5;  // a fit detection above this and 3x the median is dropped
  bool Check(std::string* why = nullptr) const;
};

// One detection of the camera in a frame set, with its object's pose solved from the others.
struct HealDetection {
  int object = 0;  // index into the calibration's objects
  int marker_id = 0;
  Rigid3d rig_from_object;
  std::array<Eigen::Vector2d, 4> corners;  // raw pixels
};

struct CameraHealSummary {
  bool ok = false;
  std::string why;          // the refusal, empty when ok
  Rigid3d rig_from_camera;  // healed (the calibrated one when refused)
  double moved_m = 0.0;     // camera centre, healed vs calibrated
  double turned_deg = 0.0;  // rotation between them
  double fit_rms_px = 0.0;  // lower median per-detection RMS of the fit
  double before_px = 0.0;   // the same on the validation sets, calibrated pose
  double after_px = 0.0;    // the same on the validation sets, healed pose
  double baseline_px = 0.0;
  int fit_detections = 0, rejected = 0, validation_detections = 0, iterations = 0;
};

// Re-solves calibration.cameras[camera].rig_from_camera: fit on `fit`, validated on
// `validation` (later sets) against baseline_px (the bump detector's). fit_sets and
// validation_sets count the frame sets behind each list (refused below the options' minimum).
// Detections of an unknown object or marker are ignored. Allocates; not for the tracking thread.
CameraHealSummary HealCamera(const Calibration& calibration, int camera,
                             std::span<const HealDetection> fit, int fit_sets,
                             std::span<const HealDetection> validation, int validation_sets,
                             double baseline_px, const CameraHealOptions& options);

}  // namespace mct
