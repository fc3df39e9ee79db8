// What moved between two calibrations of the same rig, for `mctrack report --html --previous`.
//
// Each calibration has its own frame (the rig frame is the reference camera's, the object frame
// the reference marker's), so when the reference camera itself moved, everything seems to have
// moved "as written". The frames are therefore also compared after aligning the previous one
// onto the current one on the items that did not move, found without a threshold (least median):
// each common item in turn is taken as the anchor (previous frame mapped so that it coincides),
// the anchor whose alignment gives the smallest median change wins, and the alignment is then
// refined (Horn) over the half of the items that changed least under it. The change of an item
// is |dt| + L * angle, L = the RMS distance of the current items from their centroid (1 m if
// they coincide), so a rotation counts like the displacement it causes across the rig.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/geometry/rigid.h"

namespace mct::tools {

struct FrameChange {
  std::string id;
  double written_translation_m = 0.0;  // as written: both in their own file's frame
  double written_rotation_rad = 0.0;
  double aligned_translation_m = 0.0;  // after the robust alignment above
  double aligned_rotation_rad = 0.0;
  bool in_alignment = false;  // one of the items the alignment was fitted on
};

struct FramesComparison {
  std::vector<FrameChange> items;  // ids in both, in the current order
  std::vector<std::string> only_previous, only_current;
  Rigid3d current_from_previous;  // the alignment
  double lever_m = 1.0;           // L above
};

using NamedPoses = std::vector<std::pair<std::string, Rigid3d>>;
FramesComparison CompareFrames(const NamedPoses& previous, const NamedPoses& current);

struct IntrinsicsChange {
  std::string id;
  bool same_model = true;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;  // current - previous, px
};

struct CalibrationComparison {
  FramesComparison cameras;  // rig_from_camera
  std::vector<IntrinsicsChange> intrinsics;
  // Per object id in both: object_from_marker by marker id.
  std::vector<std::pair<std::string, FramesComparison>> objects;
};

CalibrationComparison CompareCalibrations(const Calibration& previous, const Calibration& current);

}  // namespace mct::tools
