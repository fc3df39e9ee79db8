// Semantic checks on a Calibration shared by the reader and the writer, so that we never write a
// file we would refuse to read. Messages start with the key path, e.g. "cameras[1].id: ...".
#pragma once

#include <string>

#include "core/geometry/calibration.h"

namespace mct::config_internal {

// "" if valid. Rig frame = reference camera frame and object frame = reference marker frame, so
// those two transforms must be the identity (within 1e-6 rad / 1e-6 m).
std::string ValidateCalibration(const Calibration& cal);

}  // namespace mct::config_internal
