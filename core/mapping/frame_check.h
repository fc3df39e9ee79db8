// Per-frame IPPE flip check after the bundle adjustment. A frame whose rig_from_object sits on a
// mirrored solution can survive the BA with a low overall RMS: the outlier pass drops the
// detections that contradict it, and the rest fit. Each posed frame is re-scored against the
// alternatives rig_from_camera * camera_from_marker[h] * marker_from_object (every mapped
// detection of the frame, both IPPE solutions), each refined, on ALL corners of all its mapped
// detections (also those the BA rejected), Huber per corner.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/mapping/hypotheses.h"
#include "core/mapping/state.h"

namespace mct::mapping {

struct FrameCheckOptions {
  double huber_px = 2.0;          // per-corner Huber scale of the score, px
  double min_rotation_deg = 5.0;  // an alternative must differ by this much (another basin)
  double max_cost_ratio = 0.5;    // ... and cost at most this fraction of the current pose's
  int candidates_refined = 2;     // best distinct alternatives refined by Gauss-Newton
  int refine_iterations = 8;
  // A frame whose own corners cannot tell the poses apart (typically one camera seeing one small
  // marker: both IPPE solutions fit): the alternative's corner RMS within this factor of
  // max(current RMS, ambiguous_floor_px). It then takes the pose closer in rotation to the
  // nearest unambiguous frames before / after it within max_neighbour_gap_ns (smooth motion).
  double ambiguous_rms_factor = 2.0;
  double ambiguous_floor_px = 0.25;
  int64_t max_neighbour_gap_ns = 250000000;
  // Frames scored on this many threads (parallel.h; 0: one per core; MapperOptions'): the same
  // result for every count.
  int geometry_threads = 1;
  bool Check(std::string* why) const;
};

struct FrameCheckSummary {
  int frames_checked = 0;
  std::vector<int> frames_changed;  // frame indices re-solved, ascending
  int frames_ambiguous = 0;         // ... of which ambiguous ones resolved by their neighbours
  int frames_unresolved = 0;        // ambiguous, no unambiguous neighbour: pose kept
};

// Replaces the pose of every frame whose best alternative passes both tests (or wins an
// ambiguous frame by its neighbours; frame_t_ns[f] = time of frame f, may be null: no
// neighbours) and re-activates the frame's mapped detections (the BA decides again which are
// outliers). Deterministic.
FrameCheckSummary RecheckFramePoses(const HypothesisSet& hyps, const FrameCheckOptions& options,
                                    const std::vector<int64_t>* frame_t_ns, MapState* state);

}  // namespace mct::mapping
