// `recalibrate --install`: the installed world frame kept where the poses are. The camera
// alignment (core/geometry/frame_alignment.h) fits the cameras' own poses, and a camera's
// distance along its axis is the least certain part of a calibration: a detector's corner bias
// that makes markers look 0.2 % larger in one camera puts that camera 0.2 % of its working
// distance nearer (1.8 mm at 0.9 m), which no residual shows (docs/benchmarks.md). The same bias
// is in the service's detections, so in the tracking volume the new rig is consistent with
// itself; what must stay put are the object poses. Here every frame set of the session is posed
// with the installed calibration from the cameras that did not move (its object map), and the
// markers' corners under that pose are aligned (Horn) with the same corners under the new
// calibration's pose of that frame set.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/geometry/rigid.h"
#include "core/mapping/mapper.h"
#include "core/markers/detection.h"

namespace mct::tools {

struct TrajectoryAlignment {
  Rigid3d current_from_previous;
  int frame_sets = 0;    // posed by both calibrations
  int points = 0;        // marker corners aligned
  double rms_m = 0.0;    // after the alignment
  double shift_m = 0.0;  // how far it moves the tracking volume's centre vs `cameras_fit`
  double shift_rad = 0.0;
};

// nullopt (and *why) when the installed calibration has no object sharing markers with the new
// one, or fewer than 3 frame sets are posed by the installed cameras in `unmoved`.
// cameras_fit: the camera alignment, for the shift reported.
std::optional<TrajectoryAlignment> AlignOnTrajectory(const Calibration& installed,
                                                     const DetectionSession& session,
                                                     const MapperResult& result,
                                                     const std::vector<std::string>& unmoved,
                                                     const Rigid3d& cameras_fit, std::string* why);

}  // namespace mct::tools
