// The one validator of a rig model read from / written to calibration.yaml: structure first,
// then physical sanity (see calibration_validate.h for the limits and why they exist).
#include "config/calibration_validate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace mct::config_internal {
namespace {

using L = CalibrationLimits;
constexpr double kIdentityTol = 1e-6;

// Compact number text for messages: 1e+308, 1000, 0.0001.
std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

std::string Index(const char* key, size_t i) { return key + ("[" + std::to_string(i) + "]"); }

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

std::string ValidateCameraIntrinsics(const Camera& c, const std::string& key) {
  const std::string dot = key.empty() ? "" : key + ".";
  const double side = std::max(c.width, c.height);
  const std::string size = std::to_string(c.width) + "x" + std::to_string(c.height);
  for (double f : {c.fx(), c.fy()})
    if (!(f >= L::kMinFocalPerSide * side && f <= L::kMaxFocalPerSide * side))
      return dot + "K: focal length " + Num(f) + " px is implausible for a " + size +
             " image (limits " + Num(L::kMinFocalPerSide * side) + ".." +
             Num(L::kMaxFocalPerSide * side) + " px)";
  if (!(c.fy() <= L::kMaxAspect * c.fx() && c.fx() <= L::kMaxAspect * c.fy()))
    return dot + "K: fy / fx = " + Num(c.fy() / c.fx()) + " (limits 1/" + Num(L::kMaxAspect) +
           ".." + Num(L::kMaxAspect) + ")";
  if (!(c.cx() >= 0.0 && c.cx() <= c.width && c.cy() >= 0.0 && c.cy() <= c.height))
    return dot + "K: principal point (" + Num(c.cx()) + ", " + Num(c.cy()) +
           ") px is outside the " + size + " image";
  const bool radtan = c.model == CameraModel::kPinholeRadTan;
  static const char* kRadTan[] = {"k1", "k2", "p1", "p2", "k3"};
  static const char* kFisheye[] = {"k1", "k2", "k3", "k4"};
  for (int i = 0; i < NumDistortionParams(c.model); ++i) {
    const bool tangential = radtan && (i == 2 || i == 3);
    const double limit = !radtan      ? L::kMaxFisheyeCoefficient
                         : tangential ? L::kMaxRadTanTangential
                                      : L::kMaxRadTanRadial;
    const double d = c.params[4 + i];
    if (!(std::abs(d) <= limit))
      return Index((dot + "dist").c_str(), i) + " (" + (radtan ? kRadTan[i] : kFisheye[i]) +
             "): " + Num(d) + " is outside +-" + Num(limit) + " for " +
             std::string(CameraModelName(c.model));
  }
  return "";
}

namespace {

// Camera centres within reach of the reference camera and not coincident with each other.
std::string CheckCameraPlacement(const Calibration& cal) {
  for (size_t i = 0; i < cal.cameras.size(); ++i) {
    const Eigen::Vector3d& t = cal.cameras[i].rig_from_camera.translation;
    if (!(t.stableNorm() <= L::kMaxCameraDistanceM))
      return Index("cameras", i) + ".rig_from_camera.t: " + Num(t.stableNorm()) +
             " m from the reference camera (limit " + Num(L::kMaxCameraDistanceM) + " m)";
    for (size_t j = 0; j < i; ++j) {
      const double d = (t - cal.cameras[j].rig_from_camera.translation).norm();
      if (d < L::kMinCameraSeparationM)
        return Index("cameras", i) + ".rig_from_camera.t: camera '" + cal.cameras[i].camera.id +
               "' is " + Num(d) + " m from camera '" + cal.cameras[j].camera.id + "' (" +
               Index("cameras", j) + "); two cameras cannot be closer than " +
               Num(L::kMinCameraSeparationM) + " m";
    }
  }
  return "";
}

// Markers of one object: a size in range, within reach of the reference marker, and no two
// coincident. Two markers whose centres are closer than half the smaller one and which face the
// same way (normals within 90 deg) would overlap on any surface; back to back (a two-sided
// board) is fine. `key` = "objects[i]".
std::string CheckMarkerPlacement(const RigidObject& o, const std::string& key) {
  for (size_t k = 0; k < o.markers.size(); ++k) {
    const std::string mk = Index((key + ".markers").c_str(), k);
    const MarkerPlacement& m = o.markers[k];
    if (!(m.size <= L::kMaxMarkerSizeM))
      return mk + ".size: " + Num(m.size) + " m (limit " + Num(L::kMaxMarkerSizeM) + " m)";
    const Eigen::Vector3d& t = m.object_from_marker.translation;
    if (!(t.stableNorm() <= L::kMaxMarkerDistanceM))
      return mk + ".object_from_marker.t: " + Num(t.stableNorm()) +
             " m from the reference marker (limit " + Num(L::kMaxMarkerDistanceM) + " m)";
    const Eigen::Vector3d n = m.object_from_marker.rotation * Eigen::Vector3d::UnitZ();
    for (size_t j = 0; j < k; ++j) {
      const MarkerPlacement& other = o.markers[j];
      const double d = (t - other.object_from_marker.translation).norm();
      const double limit = 0.5 * std::min(m.size, other.size);
      const Eigen::Vector3d n2 = other.object_from_marker.rotation * Eigen::Vector3d::UnitZ();
      if (d < limit && n.dot(n2) > 0.0)
        return mk + ".object_from_marker: marker " + std::to_string(m.id) +
               " coincides with marker " + std::to_string(other.id) + " (" +
               Index((key + ".markers").c_str(), j) + "): centres " + Num(d) +
               " m apart, facing the same way (limit " + Num(limit) +
               " m, half the smaller marker)";
    }
  }
  return "";
}

std::string ValidateCameras(const Calibration& cal) {
  if (cal.cameras.empty()) return "cameras: no cameras";
  if (cal.cameras.size() > static_cast<size_t>(L::kMaxCameras))
    return "cameras: " + std::to_string(cal.cameras.size()) + " cameras (limit " +
           std::to_string(L::kMaxCameras) + ")";
  std::set<std::string> ids;
  for (size_t i = 0; i < cal.cameras.size(); ++i) {
    const std::string key = Index("cameras", i);
    const auto& c = cal.cameras[i];
    std::string why;
    if (!c.camera.Check(&why)) return key + ": " + why;
    if (!ids.insert(c.camera.id).second)
      return key + ".id: duplicate camera id '" + c.camera.id + "'";
    if (why = CheckPose(c.rig_from_camera); !why.empty()) return key + ".rig_from_camera: " + why;
    if (why = ValidateCameraIntrinsics(c.camera, key); !why.empty()) return why;
    if (!(c.response_gamma >= 0.2 && c.response_gamma <= 5.0))  // the detections header's range
      return key + ".response_gamma: " + Num(c.response_gamma) + " (limits 0.2..5)";
  }
  const int ref = cal.CameraIndex(cal.reference_camera);
  if (ref < 0) return "reference_camera: '" + cal.reference_camera + "' is not in cameras";
  if (!cal.rig_frame_kept && !IsIdentity(cal.cameras[ref].rig_from_camera))
    return Index("cameras", ref) +
           ".rig_from_camera: the reference camera must have the identity pose (unless "
           "rig_frame: kept)";
  return CheckCameraPlacement(cal);
}

std::string ValidateObject(const RigidObject& o, const std::string& key) {
  if (o.id.empty()) return key + ".id: empty object id";
  if (o.markers.empty()) return key + ".markers: no markers";
  std::set<int> marker_ids;
  for (size_t k = 0; k < o.markers.size(); ++k) {
    const std::string mk = Index((key + ".markers").c_str(), k);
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
  return CheckMarkerPlacement(o, key);
}

}  // namespace

std::string ValidateCalibration(const Calibration& cal) {
  if (std::string why = ValidateCameras(cal); !why.empty()) return why;
  size_t markers = 0;
  for (const auto& o : cal.objects) markers += o.markers.size();
  if (markers > static_cast<size_t>(L::kMaxMarkers))
    return "objects: " + std::to_string(markers) + " markers (limit " +
           std::to_string(L::kMaxMarkers) + ")";
  std::set<std::string> object_ids;
  for (size_t i = 0; i < cal.objects.size(); ++i) {
    const std::string key = Index("objects", i);
    if (std::string why = ValidateObject(cal.objects[i], key); !why.empty()) return why;
    if (!object_ids.insert(cal.objects[i].id).second)
      return key + ".id: duplicate object id '" + cal.objects[i].id + "'";
  }
  return "";
}

}  // namespace mct::config_internal
