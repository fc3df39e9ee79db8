// Helpers shared by the file readers/writers of config/: exact number text (shortest decimal that
// reads back to the same double) and strict parsing, camera fields <-> mct::Camera.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/camera.h"
#include "core/geometry/rigid.h"

namespace mct::config_internal {

// Shortest round-trip decimal; always has a '.' or exponent with '.', e.g. "1.0", "2.5e-06" (as
// PyYAML writes floats, so YAML 1.1 readers see a float too). Non-finite: ".nan", ".inf".
std::string FormatDouble(double v);
// Strict whole-string parses (no spaces, no trailing characters).
bool ParseDouble(std::string_view s, double* v);
bool ParseInt64(std::string_view s, int64_t* v);
std::string_view Trim(std::string_view s);
std::vector<std::string_view> SplitCommas(std::string_view line);

// Builds a camera from the file fields K = [fx, fy, cx, cy] and dist (model's coefficient count).
// The error message has no location; callers prefix file and line / key.
Result<Camera> CameraFromFields(const std::string& id, int64_t width, int64_t height,
                                const std::string& model, const std::vector<double>& K,
                                const std::vector<double>& dist);
std::vector<double> CameraK(const Camera& camera);

std::vector<double> CameraDist(const Camera& camera);

// A unit quaternion [w, x, y, z] and translation from a file. Norm must be 1 within 1e-3;
// renormalised only if off by more than 1e-12 so that exactly written values read back bit-exact.
Result<Rigid3d> RigidFromFields(const std::vector<double>& q, const std::vector<double>& t);

// The sign convention of mct::CanonicalQuaternion (w >= 0) without its renormalisation, which
// could change the last bit of a quaternion that is already unit and break exact round trips.
// Renormalises only quaternions off unit norm by more than 1e-12.
Eigen::Quaterniond FileQuaternion(const Eigen::Quaterniond& q);

}  // namespace mct::config_internal
