// Simulated rig scene: cameras (intrinsics + rig_from_camera), rigid marker objects
// (object_from_marker) and a smooth trajectory rig_from_object(t). Units m, s, px.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"

namespace mct::sim {

// rig_from_object(t) = rig_from_world * world_from_object(t), with
// world_from_object(t) = Translation(center + amp .* sin(2 pi freq t + phase))
//                        * Rotation(exp(rot_amp .* sin(2 pi rot_freq t + rot_phase))) * base
//                        * RotZ(spin_rate t)   (spin about the object's own z axis).
struct Trajectory {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d amplitude = Eigen::Vector3d::Zero();      // m
  Eigen::Vector3d frequency = Eigen::Vector3d::Zero();      // Hz
  Eigen::Vector3d phase = Eigen::Vector3d::Zero();          // rad
  Eigen::Vector3d rot_amplitude = Eigen::Vector3d::Zero();  // rad, rotation vector components
  Eigen::Vector3d rot_frequency = Eigen::Vector3d::Zero();  // Hz
  Eigen::Vector3d rot_phase = Eigen::Vector3d::Zero();      // rad
  double spin_rate = 0.0;  // rad/s about the object's z axis (turns every face to the cameras)
  Eigen::Quaterniond base = Eigen::Quaterniond::Identity();
  Rigid3d rig_from_world;  // presets define the motion in a world frame at the circle centre
  Rigid3d RigFromObject(double t_s) const;
};

struct SimObject {
  RigidObject object;  // id, reference_marker, markers with size and object_from_marker
  Trajectory trajectory;
};

struct RenderOptions {
  int supersample = 4;         // samples per pixel per axis
  double blur_sigma_px = 0.8;  // Gaussian optics blur
  double noise_sigma = 2.0;    // additive sensor noise, grey levels
  int black = 25;              // printed black, grey level
  int white = 225;             // printed white / marker margin
  double margin = 0.25;        // white quiet zone around each marker, fraction of its side
  int background_texture = 1;  // 0 flat grey, 1 smooth random texture
  // The rest of the imaging chain (capture/sim/imaging.h); the defaults leave each step out.
  double defocus_radius_px = 0.0;  // defocus disc (pillbox) PSF radius, after the Gaussian
  double motion_blur_px = 0.0;     // linear motion blur length (uniform exposure along it)
  double motion_blur_deg = 0.0;    // its direction, from the image x axis
  double gamma = 1.0;              // tone curve y = (x / 255)^(1 / gamma): 2.2 is sRGB-like
  double shoulder = 0.0;           // soft saturation of the top fraction of the range (0..0.5)
  double vignetting = 0.0;         // relative illumination lost at the image corners (0..0.8)
  bool bayer = false;              // RGGB colour sensor: mosaic, bilinear demosaic, luma
  int jpeg_quality = 0;            // 0: lossless; 1..100: baseline JPEG's DCT quantisation
  // The ISP's unsharp mask after the tone curve: y = x + sharpen (x - G_1px * x) (0: none; the
  // cameras' 0.5-1.5 steepens edges and rings beside them).
  double sharpen = 0.0;
  bool Check(std::string* why = nullptr) const;
};

struct Scene {
  std::string name;
  std::string dictionary = "DICT_4X4_50";
  std::vector<CalibratedCamera> cameras;  // cameras[0] is the reference (rig frame)
  std::vector<SimObject> objects;
  int num_frames = 300;
  double fps = 30.0;
  uint64_t seed = 1;
  RenderOptions render;

  // Conventions of every estimator: rig frame = cameras[0]'s frame (its rig_from_camera is the
  // identity), object frame = frame of its reference marker (the smallest id).
  Calibration GroundTruthCalibration() const;
  // Ground-truth pose of objects[object_index] at `frame`, expressed in the frames of
  // GroundTruthCalibration() (camera-0 rig frame, reference-marker object frame).
  Rigid3d GroundTruthRigFromObject(int object_index, int frame) const;
  // The same at any scene time (s from t = 0), e.g. a frame set's time between frames.
  Rigid3d GroundTruthRigFromObjectAt(int object_index, double t_s) const;
  // One row per frame 0..num_frames-1 (frame, t_ns, object id, pose) of objects[object_index].
  std::vector<TrajectoryRow> GroundTruthTrajectory(int object_index = 0) const;
  int64_t FrameTimeNs(int frame) const;  // frame / fps, from t = 0
  double FrameTimeS(int frame) const { return frame / fps; }
};

// Presets: "paper-r0.7", "paper-r0.9", "paper-r1.1", "paper-r1.3" (5 x 640x480 on a circle,
// four-faced object with 4 cm markers), "box" (random markers on a box), "rig3" (3 cameras),
// "fisheye" (fisheye-equidistant cameras), "tools2" / "tools3" (2 / 3 four-faced tools moving
// independently, ids 0-7, 10-17, 20-27).
std::vector<std::string> PresetNames();
Result<Scene> MakePreset(const std::string& name, uint64_t seed);

// Scene files (YAML). Reading validates every field and names the key that is wrong.
Result<Scene> ReadScene(const std::string& path);
Status WriteScene(const std::string& path, const Scene& scene);

}  // namespace mct::sim
