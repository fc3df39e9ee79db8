// Synthetic camera rings for the frame-alignment and pose-information tests: n cameras on a
// circle aimed at its centre (the world origin), poses world_from_camera (z towards the centre,
// y down), metres; angles in degrees where a parameter says deg.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "core/geometry/frame_alignment.h"
#include "core/geometry/pose_information.h"

namespace mct::synth {

constexpr double kDeg = M_PI / 180.0;

// The paper-r0.9 rig's cameras: focal length, corner noise (2-D RMS), and a detector's corner
// size bias (a marker that looks a fraction b larger puts the camera b Z nearer along its line
// of sight; measured per camera on the simulated service up to +0.21 %, docs/benchmarks.md "The
// chain end to end on a short session").
constexpr double kNoisePx = 0.055, kFocalPx = 520.0, kSizeBias = 0.004;

Rigid3d Rotation(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t);

// n cameras on a circle of radius r looking at its centre, every other one `lift` higher.
NamedPoses World(int n, double r = 1.5, double lift = 0.2);

// A rig's calibration: the world in camera `reference`'s frame.
NamedPoses InFrameOf(NamedPoses world, int reference);

// An estimate of the world: camera i along its optical axis by bias[i] of its distance (+:
// nearer the centre), every pose perturbed by a calibration's noise: per axis half a corner's
// angular noise sigma / f, laterally that times Z (measured on rig3: a mean rotation error of
// 0.025 deg for sigma / f = 0.031 deg, tools/install_calibration.h).
NamedPoses Biased(NamedPoses world, const std::vector<double>& bias, std::mt19937_64* rng);

// n draws uniform in [-half, half].
std::vector<double> Uniform(int n, double half, std::mt19937_64* rng);

// A session of the paper-r0.9 kind: an object of 8 markers (2.5 cm, two on each side face of a
// 6 cm block) wandering +-5 cm and turning up to 35 deg about the vertical in front of the
// cameras of `world`; a camera sees a marker whose face turns towards it by more than 30 deg.
PoseGeometry SessionOf(const NamedPoses& world, int frame_sets, double sigma_px,
                       std::mt19937_64* rng);

// A turn of `deg` about the axis `across` (camera frame) through the point its distance along its
// axis (what it looks at: the world origin).
Rigid3d AboutSight(const Rigid3d& p, const Eigen::Vector3d& across, double deg);

}  // namespace mct::synth
