// Test helpers for the simulated rig: marker pixel sizes and small hand-built scenes.
#pragma once

#include <vector>

#include "capture/sim/scene.h"
#include "core/markers/detection.h"

namespace mct::sim::testing {

// Mean / longest side length of the projected quadrilateral, px.
double MeanSidePx(const MarkerObservation& obs);
double MaxSidePx(const MarkerObservation& obs);

// The truth marker of `visible` that detection o matches (same id, all four corners within
// max_px); false if none. *relative_size: o's perimeter over the truth's, minus 1 (the scale a
// recalibration inherits); *mean_sq_px (may be null): o's mean squared corner error.
bool MatchTruth(const std::vector<MarkerObservation>& visible, const MarkerObservation& o,
                double max_px, double* relative_size, double* mean_sq_px = nullptr);

// One 640x480 pinhole camera at the rig origin looking down +z, no distortion, and one static
// object whose markers are given in the camera frame (rig_from_object = identity).
Scene SingleCameraScene(const std::vector<MarkerPlacement>& markers);

// A marker of side `size` at `center` (camera frame) whose face normal points along `normal`.
MarkerPlacement MarkerFacing(int id, double size, const Eigen::Vector3d& center,
                             const Eigen::Vector3d& normal);

}  // namespace mct::sim::testing
