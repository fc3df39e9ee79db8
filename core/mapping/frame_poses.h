// Per-frame rig_from_object (eq. 22-23): candidates rig_from_camera * camera_from_marker *
// marker_from_object from every detection and IPPE solution, the one with the lowest Huber
// reprojection cost over all the frame's detections wins (this resolves the IPPE ambiguity with
// the other cameras and markers), then a pose-only Gauss-Newton refinement.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/geometry/camera.h"

#include "core/mapping/hypotheses.h"
#include "core/mapping/state.h"

namespace mct::mapping {

// One detection seen as p_cam = camera_from_target * pose * point: the solvers below estimate
// `pose` (left perturbation in the target frame) with everything else fixed. For a frame
// pose = rig_from_object, target = rig, points = object_from_marker * u_l.
struct PoseObservation {
  const Camera* camera;
  Rigid3d camera_from_target;
  Eigen::Matrix3d R_ct;
  std::array<Eigen::Vector3d, 4> points;
  const std::array<Eigen::Vector2d, 4>* observed;
};

// The frame's mapped detections as pose observations of rig_from_object: only the active ones
// (the BA's outlier pass kept them), or every mapped one with include_inactive.
std::vector<PoseObservation> FrameObservations(const MapState& state, const HypothesisSet& hyps,
                                               int frame, bool include_inactive = false);

// Huber cost (per corner, delta px); stops summing once above stop_above.
double PoseCost(const std::vector<PoseObservation>& obs, const Rigid3d& pose, double delta,
                double stop_above);
// Iteratively reweighted Gauss-Newton; never increases PoseCost.
Rigid3d RefinePose(const std::vector<PoseObservation>& obs, const Rigid3d& pose, double delta,
                   int iterations);

// Standard deviation (deg) of the pose's worst-determined rotation direction for corners with
// isotropic noise sigma_px: sqrt of the largest eigenvalue of the rotation block of
// sigma^2 (J^T J)^-1 at `pose`. Large when one camera sees small near-frontal coplanar markers.
double PoseRotationStdDeg(const std::vector<PoseObservation>& obs, const Rigid3d& pose,
                          double sigma_px);

// Huber cost of the frame's active mapped detections at rig_from_object (per corner, delta px).
double FrameCost(const MapState& state, const HypothesisSet& hyps, int frame,
                 const Rigid3d& rig_from_object, double delta, double stop_above);

// Iteratively reweighted Gauss-Newton on rig_from_object only (left perturbation in the rig
// frame); never increases FrameCost.
Rigid3d RefineFramePose(const MapState& state, const HypothesisSet& hyps, int frame,
                        const Rigid3d& rig_from_object, double delta, int iterations);

// Fills state->frame_posed / rig_from_object for every frame; counts skipped frames. The frames
// are posed on `threads` threads (parallel.h), the same poses for every count.
void InitFramePoses(const HypothesisSet& hyps, double huber_px, MapState* state,
                    std::map<std::string, int>* skipped, int threads = 1);

}  // namespace mct::mapping
