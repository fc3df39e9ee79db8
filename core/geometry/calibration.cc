// Marker corner layout and look-ups on the rig model.
#include "core/geometry/calibration.h"

namespace mct {

std::array<Eigen::Vector3d, 4> MarkerCorners(double side) {
  const double h = 0.5 * side;
  return {Eigen::Vector3d(-h, h, 0.0), Eigen::Vector3d(h, h, 0.0), Eigen::Vector3d(h, -h, 0.0),
          Eigen::Vector3d(-h, -h, 0.0)};
}

const MarkerPlacement* RigidObject::Find(int marker_id) const {
  for (const auto& m : markers)
    if (m.id == marker_id) return &m;
  return nullptr;
}

int Calibration::CameraIndex(const std::string& id) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].camera.id == id) return static_cast<int>(i);
  return -1;
}

}  // namespace mct
