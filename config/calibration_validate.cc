// Semantic checks of the rig model read from / written to calibration.yaml.
#include "config/calibration_validate.h"

#include <cmath>
#include <set>

namespace mct::config_internal {
namespace {

constexpr double kIdentityTol = 1e-6;

bool IsIdentity(const Rigid3d& p) {
  return RotationAngleBetween(p, Rigid3d()) < kIdentityTol && p.translation.norm() < kIdentityTol;
}

std::string CheckPose(const Rigid3d& p) {
  const auto& q = p.rotation.coeffs();
  if (!q.allFinite() || !p.translation.allFinite()) return "non-finite pose";
  if (std::abs(q.norm() - 1.0) > 1e-6) return "rotation is not a unit quaternion";
  return "";
}

}  // namespace

std::string ValidateCalibration(const Calibration& cal) {
  if (cal.cameras.empty()) return "cameras: no cameras";
  std::set<std::string> ids;
  for (size_t i = 0; i < cal.cameras.size(); ++i) {
    const std::string key = "cameras[" + std::to_string(i) + "]";
    const auto& c = cal.cameras[i];
    std::string why;
    if (!c.camera.Check(&why)) return key + ": " + why;
    if (!ids.insert(c.camera.id).second)
      return key + ".id: duplicate camera id '" + c.camera.id + "'";
    if (why = CheckPose(c.rig_from_camera); !why.empty()) return key + ".rig_from_camera: " + why;
  }
  const int ref = cal.CameraIndex(cal.reference_camera);
  if (ref < 0) return "reference_camera: '" + cal.reference_camera + "' is not in cameras";
  if (!IsIdentity(cal.cameras[ref].rig_from_camera))
    return "cameras[" + std::to_string(ref) +
           "].rig_from_camera: the reference camera must have the identity pose";
  std::set<std::string> object_ids;
  for (size_t i = 0; i < cal.objects.size(); ++i) {
    const std::string key = "objects[" + std::to_string(i) + "]";
    const auto& o = cal.objects[i];
    if (o.id.empty()) return key + ".id: empty object id";
    if (!object_ids.insert(o.id).second) return key + ".id: duplicate object id '" + o.id + "'";
    if (o.markers.empty()) return key + ".markers: no markers";
    std::set<int> marker_ids;
    for (size_t k = 0; k < o.markers.size(); ++k) {
      const std::string mk = key + ".markers[" + std::to_string(k) + "]";
      const auto& m = o.markers[k];
      if (m.id < 0) return mk + ".id: marker ids must be non-negative";
      if (!marker_ids.insert(m.id).second)
        return mk + ".id: duplicate marker id " + std::to_string(m.id);
      if (!std::isfinite(m.size) || !(m.size > 0.0)) return mk + ".size: must be positive";
      if (std::string why = CheckPose(m.object_from_marker); !why.empty())
        return mk + ".object_from_marker: " + why;
    }
    const MarkerPlacement* rm = o.Find(o.reference_marker);
    if (rm == nullptr)
      return key + ".reference_marker: marker " + std::to_string(o.reference_marker) +
             " is not in markers";
    if (!IsIdentity(rm->object_from_marker))
      return key + ".reference_marker: the reference marker must have the identity pose";
  }
  return "";
}

}  // namespace mct::config_internal
