// The rig model shared by mapping, tracking and files: cameras with rig_from_camera (rig frame =
// reference camera frame, or one kept from an earlier calibration) and rigid objects with
// object_from_marker (object frame = reference marker frame). Marker frame: centre, x right, y up,
// z out of the face.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/camera.h"
#include "core/geometry/rigid.h"

namespace mct {

// Corner c_i of a marker of side s in its own frame, OpenCV detection order:
// c0 = (-s/2, +s/2, 0), c1 = (+s/2, +s/2, 0), c2 = (+s/2, -s/2, 0), c3 = (-s/2, -s/2, 0).
std::array<Eigen::Vector3d, 4> MarkerCorners(double side);

struct CalibratedCamera {
  Camera camera;
  Rigid3d rig_from_camera;
  // The camera's response (tone curve), linear light = 255 (recorded / 255)^response_gamma; 1:
  // linear. The one its detections were made with (DetectionSession::response_gamma), or, from
  // `recalibrate --install` of detections stating none, the installed calibration's (it says
  // so): the live detector uses it either way.
  double response_gamma = 1.0;
};

struct MarkerPlacement {
  int id = -1;
  double size = 0.0;  // side length, m
  Rigid3d object_from_marker;
};

struct RigidObject {
  std::string id;
  int reference_marker = -1;
  std::vector<MarkerPlacement> markers;  // sorted by id
  const MarkerPlacement* Find(int marker_id) const;
};

struct Calibration {
  std::string reference_camera;
  // false: the rig frame is reference_camera's frame (its pose is the identity). true: the rig
  // frame was kept from an earlier calibration of the same rig (`mctrack recalibrate --install`
  // aligns a recalibration onto the installed one on the cameras that did not move), so no
  // camera need have the identity pose; reference_camera names the camera whose frame it was.
  bool rig_frame_kept = false;
  std::vector<CalibratedCamera> cameras;
  std::vector<RigidObject> objects;
  int CameraIndex(const std::string& id) const;  // -1 if absent
};

// One row of trajectory.csv: the pose of one object in one frame set.
struct TrajectoryRow {
  int64_t frame = 0;
  int64_t t_ns = 0;
  std::string object;
  Rigid3d rig_from_object;
  double rms_px = 0.0;
  int cameras = 0;
  int markers = 0;
};

}  // namespace mct
