// The one validator of a Calibration: structure (ids, reference frames) and physical sanity
// (finite, unit quaternions, distances, distortion and intrinsics in physical ranges, nothing
// coincident). Used by the calibration.yaml reader (so by `mctrackd --check-config`, the
// daemon's start and SIGHUP reload, `mctrack report` and `import`) and by the writer, so that
// we never write a file we would refuse to read. Messages start with the key path, e.g.
// "cameras[2].rig_from_camera.t: 1e+308 m from the reference camera (limit 1000 m)".
#pragma once

#include <string>

#include "core/geometry/calibration.h"

namespace mct::config_internal {

// Limits far outside any real rig, lens or marker: they only refuse broken or hostile files
// (docs/formats.md lists them). Not options: every reader must agree on what a valid file is.
struct CalibrationLimits {
  static constexpr int kMaxCameras = 256;
  static constexpr int kMaxMarkers = 4096;                 // over all objects
  static constexpr double kMaxCameraDistanceM = 1000.0;    // camera centre from the reference
  static constexpr double kMinCameraSeparationM = 1e-3;    // between two camera centres
  static constexpr double kMaxMarkerSizeM = 10.0;          // side of the black square
  static constexpr double kMaxMarkerDistanceM = 100.0;     // marker centre from the reference
  static constexpr double kMaxRadTanRadial = 1000.0;       // |k1|, |k2|, |k3| of pinhole-radtan
  static constexpr double kMaxRadTanTangential = 1.0;      // |p1|, |p2|
  static constexpr double kMaxFisheyeCoefficient = 100.0;  // |k1..k4| of fisheye-equidistant
  // Focal lengths fx, fy (px) within these multiples of the larger image side: from a
  // 0.6 deg telephoto to beyond a 220 deg fisheye; fy / fx within [1/3, 3] (anamorphic 2x).
  static constexpr double kMinFocalPerSide = 0.05;
  static constexpr double kMaxFocalPerSide = 100.0;
  static constexpr double kMaxAspect = 3.0;
};

// The intrinsics' part of ValidateCalibration, for every reader of a camera model (also the
// detections header): focal lengths plausible for the image size, principal point inside the
// image, distortion within the model's bounds. "" or "KEY.K: ..." / "KEY.dist[0] (k1): ..."
// (no "KEY." when `key` is empty). Expects Camera::Check to pass.
std::string ValidateCameraIntrinsics(const Camera& camera, const std::string& key);

// "" if valid, else the first problem, starting with its key path. Rig frame = reference
// camera frame and object frame = reference marker frame, so those two transforms must be the
// identity (within 1e-6 rad / 1e-6 m).
std::string ValidateCalibration(const Calibration& cal);

}  // namespace mct::config_internal
