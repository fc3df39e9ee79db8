// What moved between two calibrations of the same rig, for `mctrack report --html --previous` and
// `mctrack recalibrate --install`: the cameras and each object's markers aligned on the items
// that did not move (core/geometry/frame_alignment.h, one implementation for both).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/geometry/frame_alignment.h"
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
FrameChange ToFrameChange(const AlignedItem& a);

struct FramesComparison {
  std::vector<FrameChange> items;  // ids in both, in the current order
  std::vector<std::string> only_previous, only_current;
  Rigid3d current_from_previous;  // the alignment
  double lever_m = 1.0;
  Consensus consensus = Consensus::kEmpty;
};

FramesComparison CompareFrames(const NamedPoses& previous, const NamedPoses& current,
                               const FrameAlignmentOptions& options = {});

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

// cameras: options for rig_from_camera; markers: for object_from_marker (by marker id as text).
CalibrationComparison CompareCalibrations(const Calibration& previous, const Calibration& current,
                                          const FrameAlignmentOptions& cameras = {},
                                          const FrameAlignmentOptions& markers = {});

}  // namespace mct::tools
