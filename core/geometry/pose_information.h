// How well a calibration determines each camera's pose in the rig, from what it saw: the
// covariance of the cameras' poses implied by the corner noise of every detection, with the
// object's pose in each frame set and the marker map estimated with them (a bundle adjustment's
// Fisher information in a pinhole approximation of the lenses, its inverse marginalised onto each
// camera). The frame sets' poses are eliminated frame set by frame set (Schur complement), so the
// cost is that of a dense matrix of 6 x (cameras + markers).
//
// The rig's own frame is free (moving every camera and every object pose together changes no
// corner): the covariance is taken in the least-squares frame of all the cameras (the
// pseudo-inverse), as `recalibrate --install` aligns two calibrations on the cameras that agree.
// A turn about the point a camera looks at shows only through the depth extent of what it sees in
// one frame set, across frame sets through the object's path in depth as far as the other cameras
// and the map pin the object down; this weighs all of that.
// Left out: the intrinsics' error and a detector's bias (a lower bound on the spread, Cramer-Rao).
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/frame_alignment.h"

#include "core/geometry/rigid.h"

namespace mct {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct PinholeSensor {
  Rigid3d rig_from_camera;
  double focal_px = 0.0;
  double sigma_px = 0.0;  // corner noise per image coordinate
};

struct MapMarker {
  Rigid3d object_from_marker;
  double side_m = 0.0;
  bool fixed = false;  // an object's reference marker (its frame), or a map taken as known
};

struct PoseGeometry {
  std::vector<PinholeSensor> cameras;
  std::vector<MapMarker> markers;  // every object's, by index
  struct Sighting {
    int camera = -1, marker = -1;  // indices
  };
  struct FrameSet {  // one rigid object in one frame set
    Rigid3d rig_from_object;
    std::vector<Sighting> seen;
  };
  std::vector<FrameSet> frame_sets;
};

// The cameras' joint covariance (6 x 6 blocks, camera i at row 6 i): each pose perturbed in its own
// frame, rig_from_camera * exp(d), d = (rotation vector, translation) in rad and m. nullopt when
// the problem is degenerate beyond the rig's frame (a camera or marker the data leaves free).
std::optional<Eigen::MatrixXd> CameraPoseCovariance(const PoseGeometry& g);

// Per camera: its covariance with the other cameras held where they are (the map and the frame
// sets' poses estimated with it), what it adds to a rig whose other cameras an alignment fixes.
std::optional<std::vector<Matrix6d>> CameraPoseCovarianceGivenOthers(const PoseGeometry& g);

// From a camera's pose covariance, the standard deviations of what frame_alignment.h judges: its
// turn about `axis` (unit, its frame: its line of sight) and across it, and the position of the
// point `sight_m` along that axis (what it looks at) as it sees it, across the axis and along it
// (across: the larger of the two principal ones).
struct PoseSpread {
  double about_rad = 0.0, across_rad = 0.0, aside_m = 0.0, along_m = 0.0;
};
PoseSpread SpreadOf(const Matrix6d& covariance, const Eigen::Vector3d& axis, double sight_m);

// A camera's tolerance tightened or widened to what its data determines: its turns and its sight
// point's aside at k times their spread, the turns never below floor_rad (one corner's angle) and
// the aside never below the tolerance's own (recalibrate --install; its tests).
FrameTolerance ToleranceFromSpread(FrameTolerance tolerance, const PoseSpread& spread, double k,
                                   double floor_rad);

}  // namespace mct
