// Synthetic tracking data: cameras on a circle aimed at its centre (640x480, radtan), rigid
// objects with two 4 cm markers on each of four faces; exact projected corners + seeded noise,
// kept when the marker faces the camera and its corners are inside the image. Rig = camera 0;
// object frame = the reference (lowest id) marker's frame, as in a mapper calibration.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/markers/detection.h"

namespace mct::synth {

struct TrackingSynthOptions {
  int num_cameras = 5;
  double radius = 0.9;  // m
  double height = 0.3;  // m, cameras above the object centre
  double focal = 520.0;
  double marker_size = 0.04;
  double face_offset = 0.05;  // m
  int num_objects = 1;        // object k has marker ids 10k .. 10k+7, placed 0.15 m apart
  double min_facing_cos = 0.25;
  // Instead of the four faces: the 8 markers in a 2x4 grid on the top face (slightly tilted),
  // so that every camera sees all of them (use height ~0.6 m); for the benchmark.
  bool top_grid = false;
};

struct TrackingRig {
  TrackingSynthOptions options;
  Calibration calibration;
  std::vector<Rigid3d> world_from_camera;
  Rigid3d rig_from_world;
};

TrackingRig MakeTrackingRig(const TrackingSynthOptions& options);

using PerCamera = std::vector<std::vector<MarkerObservation>>;

// Smooth motion of object k at time t (s): rig_from_object in the object (reference marker) frame.
Rigid3d TruthPose(const TrackingRig& rig, int object, double t_s);

// Detections of every object at the given rig_from_object poses (one per object).
PerCamera Render(const TrackingRig& rig, const std::vector<Rigid3d>& rig_from_object,
                 double noise_px, std::mt19937_64* rng);

// Keeps only the detections of camera `camera` (and of marker `marker_id` if >= 0).
PerCamera Keep(const PerCamera& in, int camera, int marker_id = -1);
int CountDetections(const PerCamera& in);

}  // namespace mct::synth
