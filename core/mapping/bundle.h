// Bundle adjustment of eq. 7 with Ceres: per non-reference camera camera_from_rig, per
// non-reference marker object_from_marker, per frame rig_from_object (unit quaternion on
// EigenQuaternionManifold + translation), optionally per-camera intrinsics; 8 residuals per
// detection through ProjectPoint<T> (distortion inside), Huber on the detection's corner RMS.
#pragma once

#include <set>

#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/mapping/state.h"

namespace ceres {
class CostFunction;
}

namespace mct::mapping {

// The residual of one detection, parameter blocks (camera_from_rig, rig_from_object,
// object_from_marker), each 7 doubles [qx qy qz qw tx ty tz]; analytic or autodiff Jacobians
// (the bundle uses the analytic one unless intrinsics are refined). free_size (analytic only):
// the marker's apparent size eliminated, as for a steep view. Exposed for tests.
ceres::CostFunction* MakeDetectionCost(const Detection& d, const Camera& camera, bool analytic,
                                       bool free_size = false);

struct BundleSummary {
  int iterations = 0;
  int outliers = 0;  // detections dropped by the outlier pass
  // Detections seen too steeply (max_view_angle_deg) fitted in the final solve with their size
  // eliminated; the RMS and the reports judge them at their true size.
  int steep = 0;
  double initial_rms_px = 0.0;
  double final_rms_px = 0.0;
  bool converged = false;
  std::string report;  // Ceres BriefReport of the last solve
};

// RMS over the 4 corners of every active detection in posed frames, px.
double StateRmsPx(const MapState& state, const HypothesisSet& hyps);

// What the bundle adjustment holds constant. One object: the reference camera and marker.
// Several objects (multi_object.h): each object's reference marker (each object frame is its
// own gauge); a rig held fixed (add-object): every camera.
struct BundleGauge {
  int reference_camera = 0;
  bool all_cameras_fixed = false;
  std::set<int> fixed_markers;
};

BundleSummary RunBundle(const HypothesisSet& hyps, const BundleGauge& gauge,
                        const MapperOptions& options, MapState* state);

// Optimises *state in place; reference_camera / reference_marker stay fixed (gauge).
BundleSummary RunBundle(const HypothesisSet& hyps, int reference_camera, int reference_marker,
                        const MapperOptions& options, MapState* state);

}  // namespace mct::mapping
