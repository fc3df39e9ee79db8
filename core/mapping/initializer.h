// Initial marker map (eq. 18-21 -> medoid -> MST) and rig (eq. 10-13, extended through the
// object: cameras seeing different markers of the object in the same frame are linked too).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/rigid.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"

namespace mct::mapping {

struct MarkerMapInit {
  int reference_marker = -1;
  std::map<int, Rigid3d> object_from_marker;  // mapped markers only (object = reference marker)
  // The markers detected but not linked to the reference, by marker-pair component, each in its
  // smallest id's frame (component_from_marker): rigid pieces whose place on the object is not
  // yet known.
  std::vector<std::map<int, Rigid3d>> loose_components;
};

// The loose components' marker ids, sorted.
std::vector<int> UnconnectedMarkers(const MarkerMapInit& markers);

struct RigInit {
  std::vector<bool> mapped;              // per session camera
  std::vector<Rigid3d> rig_from_camera;  // identity when !mapped
};

// Alternative initialisations (retries when the first one ends in a wrong optimum): pair-wise
// medoids over the hypotheses of unambiguous detections where a pair has enough of them, other
// medoid samples, and the tree composed from another root (the MST's edges do not depend on the
// root, so this only changes rounding; kept as a cheap perturbation, the others matter).
struct MarkerMapVariant {
  int tree_root_rank = 0;  // k-th marker of the reference component (by id) roots the tree
  bool prefer_unambiguous = false;
  uint64_t seed_salt = 0;  // re-seeds the sampled medoids and the resection samples
  bool best_only = false;  // map and rig from the better IPPE solution of every detection only
};

// Reference: options.reference_marker, else the smallest id of the component with the most
// detections. Fails if the requested reference marker was never detected. The map is always
// expressed in the reference marker's frame, whatever the variant's tree root.
Result<MarkerMapInit> InitMarkerMap(const HypothesisSet& hyps, const MapperOptions& options,
                                    const MarkerMapVariant& variant = {});

// camera_i_from_camera_j candidates from every frame where both cameras see mapped markers, or
// markers of the same loose component (a rigid piece: its own frame serves as well).
RigInit InitRig(const HypothesisSet& hyps, const MarkerMapInit& markers, int num_cameras,
                int reference_camera, const MapperOptions& options);

// Loose components (markers never in one image with a linked marker: the object's faces each
// seen alone, as small or blurred markers are when only near-frontal views decode) placed through
// the rig: in a frame where mapped camera i sees linked markers and mapped camera j sees loose
// component C, object_from_C = (rig_from_ci ci_from_object)^-1 rig_from_cj cj_from_C for every
// IPPE combination, reduced to its sampled medoid as a marker pair is. Returns the number of
// markers placed (moved from `loose_components` to `object_from_marker`).
int PlaceMarkersThroughRig(const HypothesisSet& hyps, const RigInit& rig,
                           const MapperOptions& options, MarkerMapInit* markers);

struct MapRigInit {
  MarkerMapInit markers;
  RigInit rig;
  int placed_through_rig = 0;  // markers PlaceMarkersThroughRig added, over all rounds
};

// InitMarkerMap, InitRig, then rounds of PlaceMarkersThroughRig and InitRig on the grown map while
// markers are placed: the cameras that see only placed markers are then linked too.
Result<MapRigInit> InitMapAndRig(const HypothesisSet& hyps, const MapperOptions& options,
                                 const MarkerMapVariant& variant, int num_cameras,
                                 int reference_camera);

}  // namespace mct::mapping
