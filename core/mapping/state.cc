// Evaluation helpers of the eq. 7 model in doubles (the Ceres functor has its own templated
// copy of the same chain).
#include "core/mapping/state.h"

#include "core/geometry/calibration.h"

namespace mct::mapping {

bool DetectionMapped(const MapState& state, const Detection& d) {
  return state.camera_mapped[d.camera] && state.object_from_marker.count(d.marker) > 0;
}

bool DetectionResiduals(const MapState& state, const Detection& d, const Rigid3d& rig_from_object,
                        std::array<Eigen::Vector2d, 4>* residuals) {
  const Rigid3d camera_from_marker =
      state.camera_from_rig[d.camera] * rig_from_object * state.object_from_marker.at(d.marker);
  const auto corners = MarkerCorners(d.side);
  for (int l = 0; l < 4; ++l) {
    Eigen::Vector2d uv;
    if (!Project(state.cameras[d.camera], camera_from_marker * corners[l], &uv)) return false;
    (*residuals)[l] = uv - d.corners[l];
  }
  return true;
}

double DetectionSquaredError(const MapState& state, const Detection& d) {
  std::array<Eigen::Vector2d, 4> r;
  if (!DetectionResiduals(state, d, state.rig_from_object[d.frame], &r)) return -1.0;
  double sum = 0.0;
  for (const auto& v : r) sum += v.squaredNorm();
  return sum;
}

}  // namespace mct::mapping
