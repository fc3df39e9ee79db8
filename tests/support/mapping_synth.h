// Synthetic mapping data: N cameras on a circle aimed at its centre, a four-faced object with two
// markers per face moving and spinning inside; exact projected corners + seeded Gaussian noise,
// kept when the marker faces the camera and all corners are inside the image. Rig = camera 0.
#pragma once

#include <cstdint>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/mapping/mapper.h"
#include "core/markers/detection.h"

namespace mct::synth {

struct MappingSynthOptions {
  int num_cameras = 5;
  double radius = 0.9;  // m, circle of the cameras
  double height = 0.3;  // m, cameras above the object's mean height
  CameraModel model = CameraModel::kPinholeRadTan;
  double focal = 520.0;  // px
  double marker_size = 0.04;
  double face_offset = 0.05;  // m, faces at +-face_offset from the object centre
  int num_frames = 150;
  double noise_px = 0.2;
  double min_facing_cos = 0.25;  // marker normal vs direction to the camera
  uint64_t seed = 7;
  // Objects moving independently; object k > 0 has marker ids 10 k .. 10 k + 7, is named
  // "tool<k>" and moves on its own path beside object 0 (1: the single-object data as before).
  int num_objects = 1;
  // A marker turning about its own centre and normal (a knob on the object): marker id
  // `spinning_marker` is rotated by spin_deg * sin(frame / 7) in frame `frame`; its centre stays
  // rigid with the object, so only the relative rotation of its pairs shows it. -1: none.
  int spinning_marker = -1;
  double spin_deg = 0.0;
};

struct MappingSynth {
  DetectionSession session;
  Calibration truth;                     // object "object": body frame, not a marker frame
  std::vector<Rigid3d> rig_from_object;  // per frame, body frame (object 0)
  std::vector<std::vector<Rigid3d>> rig_from_objects;  // [object][frame], body frames
  int detections = 0;
};

MappingSynth MakeMappingSynth(const MappingSynthOptions& options);

struct MappingErrors {
  double camera_max_m = 0.0;  // camera centres, after rigid alignment
  double marker_max_m = 0.0;  // marker corners in the object frame, after rigid alignment
  double pose_mean_m = 0.0;   // rig_from_object translation of the reference marker frame
  double pose_mean_deg = 0.0;
  double pose_max_deg = 0.0;
  int frames_compared = 0;
};

// Compares a mapper result with the truth (cameras by id, markers by id, frames by number).
MappingErrors CompareWithTruth(const MappingSynth& synth, const MapperResult& result);
// The same for truth object `object_index`: its markers, and the trajectory rows of its id, in
// a result holding several objects (matched by id).
MappingErrors CompareObjectWithTruth(const MappingSynth& synth, const MapperResult& result,
                                     int object_index);

}  // namespace mct::synth
