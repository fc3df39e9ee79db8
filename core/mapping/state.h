// The unknowns of eq. 7 shared by the initialiser, the bundle adjustment and the reports.
// Detection (t, c, m) predicts corner l at camera_from_rig[c] * rig_from_object[t] *
// object_from_marker[m] * u_l, projected through cameras[c] (distortion included).
#pragma once

#include <array>
#include <map>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/camera.h"
#include "core/geometry/rigid.h"
#include "core/mapping/hypotheses.h"

namespace mct::mapping {

struct MapState {
  std::vector<Camera> cameras;
  std::vector<bool> camera_mapped;
  std::vector<Rigid3d> camera_from_rig;
  std::map<int, Rigid3d> object_from_marker;
  std::vector<bool> frame_posed;
  std::vector<Rigid3d> rig_from_object;
  std::vector<bool> detection_active;  // per HypothesisSet detection (false: unusable/outlier)
};

// Both its camera and marker are mapped (the frame need not be posed).
bool DetectionMapped(const MapState& state, const Detection& d);

// Corner residuals predicted - observed for a given rig_from_object; false if a corner is behind
// the camera.
bool DetectionResiduals(const MapState& state, const Detection& d, const Rigid3d& rig_from_object,
                        std::array<Eigen::Vector2d, 4>* residuals);

// Sum of squared corner residuals of an active detection of a posed frame; -1 if not evaluable.
double DetectionSquaredError(const MapState& state, const Detection& d);

}  // namespace mct::mapping
