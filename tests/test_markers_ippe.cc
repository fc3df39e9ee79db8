// SolveMarkerPose: IPPE hypotheses of a square marker through pinhole and fisheye cameras.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "core/geometry/calibration.h"
#include "core/markers/ippe.h"

namespace mct {
namespace {

Camera PinholeCamera() {
  Camera cam;
  cam.id = "pin";
  cam.width = 640;
  cam.height = 480;
  cam.model = CameraModel::kPinholeRadTan;
  cam.params = {600.0, 600.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.001, 0.0};
  return cam;
}

Camera FisheyeCamera() {
  Camera cam;
  cam.id = "fish";
  cam.width = 1280;
  cam.height = 800;
  cam.model = CameraModel::kFisheyeEquidistant;
  cam.params = {400.0, 400.0, 640.0, 400.0, -0.02, 0.01, -0.003, 0.0005, 0.0};
  return cam;
}

std::array<Eigen::Vector2d, 4> ProjectCorners(const Camera& cam, const Rigid3d& camera_from_marker,
                                              double side) {
  std::array<Eigen::Vector2d, 4> uv;
  const auto obj = MarkerCorners(side);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(Project(cam, camera_from_marker * obj[i], &uv[i]));
  return uv;
}

bool SamePose(const Rigid3d& a, const Rigid3d& b, double rot_tol, double t_tol) {
  return RotationAngleBetween(a, b) < rot_tol && (a.translation - b.translation).norm() < t_tol;
}

Rigid3d Pose(const Eigen::Vector3d& aa, const Eigen::Vector3d& t) {
  return Rigid3d::FromAngleAxis(aa, t);
}

TEST(MarkerIppe, ObliqueNearMarkerBestSolutionIsTruthAndUnambiguous) {
  const Camera cam = PinholeCamera();
  // 5 cm marker at 30 cm, tilted ~50 deg: perspective breaks the planar ambiguity.
  const Rigid3d truth = Pose(Eigen::Vector3d(0.7, 0.5, 0.2), Eigen::Vector3d(0.03, -0.02, 0.3));
  const auto uv = ProjectCorners(cam, truth, 0.05);
  const auto h = SolveMarkerPose(cam, uv, 0.05);
  ASSERT_TRUE(h.has_value());
  EXPECT_EQ(h->num_solutions, 2);
  EXPECT_TRUE(SamePose(h->camera_from_marker[0], truth, 1e-6, 1e-7));
  EXPECT_LT(h->rms_px[0], 1e-6);
  EXPECT_LE(h->rms_px[0], h->rms_px[1]);
  EXPECT_GT(h->ambiguity_ratio, 100.0);
  EXPECT_TRUE(std::isfinite(h->ambiguity_ratio));
  // The second hypothesis is a genuinely different pose (the mirrored tilt).
  EXPECT_GT(RotationAngleBetween(h->camera_from_marker[0], h->camera_from_marker[1]), 0.1);
}

TEST(MarkerIppe, SmallFrontoParallelFarMarkerWithNoiseIsAmbiguous) {
  const Camera cam = PinholeCamera();
  // 4 cm marker at 2 m (~12 px) nearly facing the camera: both flips fit the noise equally.
  const Rigid3d truth =
      Pose(Eigen::Vector3d(M_PI + 0.05, 0.03, 0.0), Eigen::Vector3d(0.1, 0.05, 2.0));
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3);
  int ambiguous = 0, found = 0;
  const int trials = 20;
  for (int trial = 0; trial < trials; ++trial) {
    auto uv = ProjectCorners(cam, truth, 0.04);
    for (auto& p : uv) p += Eigen::Vector2d(noise(rng), noise(rng));
    const auto h = SolveMarkerPose(cam, uv, 0.04);
    ASSERT_TRUE(h.has_value());
    EXPECT_GE(h->ambiguity_ratio, 1.0);
    if (h->ambiguity_ratio < 1.5) ++ambiguous;
    // Truth is one of the two hypotheses (up to the noise-induced tilt error).
    if (SamePose(h->camera_from_marker[0], truth, 0.35, 0.1) ||
        SamePose(h->camera_from_marker[1], truth, 0.35, 0.1))
      ++found;
  }
  EXPECT_GE(ambiguous, trials * 3 / 4);
  EXPECT_GE(found, trials * 3 / 4);
}

TEST(MarkerIppe, NoiseFreeRecoversTruthAmongSolutionsForManyPoses) {
  const Camera cam = PinholeCamera();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    // Marker facing the camera (rotated by pi about x) then tilted up to ~60 deg.
    const Eigen::Quaterniond face(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    const Eigen::Vector3d tilt(0.9 * u(rng), 0.9 * u(rng), 3.0 * u(rng));
    const Eigen::Quaterniond q =
        face * Eigen::Quaterniond(Eigen::AngleAxisd(tilt.norm(), tilt.normalized()));
    const Eigen::Vector3d t(0.2 * u(rng), 0.15 * u(rng), 0.6 + 0.5 * (u(rng) + 1.0));
    const Rigid3d truth(q, t);
    const auto uv = ProjectCorners(cam, truth, 0.05);
    const auto h = SolveMarkerPose(cam, uv, 0.05);
    ASSERT_TRUE(h.has_value()) << trial;
    EXPECT_TRUE(SamePose(h->camera_from_marker[0], truth, 1e-5, 1e-5) ||
                SamePose(h->camera_from_marker[1], truth, 1e-5, 1e-5))
        << trial;
    EXPECT_LT(h->rms_px[0], 1e-5) << trial;
  }
}

TEST(MarkerIppe, FisheyeCameraOffAxis) {
  const Camera cam = FisheyeCamera();
  // ~55 deg off the optical axis, where the equidistant projection bends straight edges strongly.
  const Rigid3d truth = Pose(Eigen::Vector3d(2.6, 0.4, 0.3), Eigen::Vector3d(0.55, 0.2, 0.4));
  const auto uv = ProjectCorners(cam, truth, 0.06);
  const auto h = SolveMarkerPose(cam, uv, 0.06);
  ASSERT_TRUE(h.has_value());
  EXPECT_TRUE(SamePose(h->camera_from_marker[0], truth, 1e-6, 1e-7));
  EXPECT_LT(h->rms_px[0], 1e-6);
}

TEST(MarkerIppe, DegenerateQuadIsRejected) {
  const Camera cam = PinholeCamera();
  std::array<Eigen::Vector2d, 4> line = {Eigen::Vector2d(100, 100), Eigen::Vector2d(120, 110),
                                         Eigen::Vector2d(140, 120), Eigen::Vector2d(160, 130)};
  EXPECT_FALSE(SolveMarkerPose(cam, line, 0.05).has_value());
  std::array<Eigen::Vector2d, 4> point;
  point.fill(Eigen::Vector2d(200, 200));
  EXPECT_FALSE(SolveMarkerPose(cam, point, 0.05).has_value());
  // Non-positive side and corners the model cannot undistort.
  const Rigid3d truth = Pose(Eigen::Vector3d(M_PI, 0, 0), Eigen::Vector3d(0, 0, 0.5));
  EXPECT_FALSE(SolveMarkerPose(cam, ProjectCorners(cam, truth, 0.05), 0.0).has_value());
  std::array<Eigen::Vector2d, 4> nan_corners = ProjectCorners(cam, truth, 0.05);
  nan_corners[2] = Eigen::Vector2d(std::nan(""), 1.0);
  EXPECT_FALSE(SolveMarkerPose(cam, nan_corners, 0.05).has_value());
}

}  // namespace
}  // namespace mct
