// Accuracy of an estimated calibration + trajectory against ground truth, as in the paper's
// Table 1: errors after a rigid alignment (Horn, no scale fitted) to the truth.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"

namespace mct {

struct AccuracySummary {
  int cameras = 0;
  double camera_translation_mm = 0.0;  // mean camera-centre distance after alignment
  double camera_rotation_deg = 0.0;    // mean camera orientation error after alignment
  int markers = 0;
  double configuration_mm = 0.0;  // mean marker-corner distance after aligning the object frames
  double scale_error = 0.0;       // |scale - 1| of a similarity fit of the marker corners
  // Object poses as in the paper: the estimated trajectory (object-origin positions) rigidly
  // aligned to the true one, object frames aligned by their marker corners.
  int frames = 0;
  double object_translation_mm = 0.0;  // mean
  double object_rotation_deg = 0.0;    // mean
  double object_translation_median_mm = 0.0;
  double object_rotation_median_deg = 0.0;
  double object_rotation_max_deg = 0.0;
  int object_rotation_over_1deg = 0;  // frames rotated > 1 deg (issue 9's small-marker target)
  // Without any alignment: rig frame = reference camera frame in both (what a user of the
  // tracker gets), object frames aligned by their marker corners only.
  double object_translation_direct_mm = 0.0;  // mean
  double object_rotation_direct_deg = 0.0;    // mean
};

// Cameras are matched by id and markers by id (the estimate's first object and the truth object
// sharing most of its marker ids, with that object's truth rows); frames by number.
// Fails when fewer than 3 cameras / markers can be matched for an alignment.
Result<AccuracySummary> EvaluateAccuracy(const Calibration& estimate,
                                         const std::vector<TrajectoryRow>& estimate_trajectory,
                                         const Calibration& truth,
                                         const std::vector<TrajectoryRow>& truth_trajectory);

}  // namespace mct
