// calibration.yaml (format mctrack-calibration v1) and trajectory.csv, see docs/formats.md.
#pragma once

#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"

namespace mct {

Result<Calibration> ReadCalibration(const std::string& path);
// The same from the file's bytes already read (`path` names it in messages): a reader that
// must know exactly which content it parsed (mctrackd's calibration id) reads once.
Result<Calibration> ParseCalibration(const std::string& path, const std::string& text);
Status WriteCalibration(const std::string& path, const Calibration& calibration);
std::string CalibrationToYaml(const Calibration& calibration);

// Header: frame,t_ns,object,qw,qx,qy,qz,tx,ty,tz,rms_px,cameras,markers
Result<std::vector<TrajectoryRow>> ReadTrajectory(const std::string& path);
Status WriteTrajectory(const std::string& path, const std::vector<TrajectoryRow>& rows);

}  // namespace mct
