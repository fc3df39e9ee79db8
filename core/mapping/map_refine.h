// Re-estimation of the marker map and the rig from the frame poses (block coordinate descent
// before the bundle adjustment). Each marker / camera pose is chosen among its own IPPE-derived
// candidates by the Huber reprojection cost over (a sample of) all its detections, then refined
// by Gauss-Newton; frames are then re-selected. A marker seen from many frames and cameras
// disambiguates its IPPE flips, which single-image pairs (eq. 18) cannot with small markers.
#pragma once

#include <map>
#include <string>

#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/mapping/state.h"

namespace mct::mapping {

void RefineMapByResection(const HypothesisSet& hyps, int reference_camera, int reference_marker,
                          const MapperOptions& options, MapState* state);

}  // namespace mct::mapping
