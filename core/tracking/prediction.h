// Where a tracked object's markers should appear in a camera at a time t (for the ROI detector):
// corners of rig_from_object(t) * object_from_marker * MarkerCorners(size), projected with the
// camera's distortion, in raw pixels and OpenCV corner order (c0..c3 of core/geometry).
#pragma once

#include "core/markers/roi_detector.h"

namespace mct {

// The ROI detector's input type (core/markers/roi_detector.h: id + 4 raw-pixel corners).
using MarkerPrediction = PredictedMarker;

}  // namespace mct
