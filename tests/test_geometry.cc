// Camera models (analytic Jacobians vs central differences, unprojection round trips), rigid
// transforms and Horn alignment.
#include <random>

#include <gtest/gtest.h>

#include "core/geometry/calibration.h"
#include "core/geometry/camera.h"
#include "core/geometry/horn.h"
#include "core/geometry/rigid.h"

namespace mct {
namespace {

Camera RadTanCamera() {
  Camera c;
  c.id = "cam0";
  c.width = 640;
  c.height = 480;
  c.model = CameraModel::kPinholeRadTan;
  c.params = Intrinsics{520.0, 515.0, 321.0, 238.0, -0.12, 0.05, 0.0007, -0.0004, 0.01};
  return c;
}

Camera FisheyeCamera() {
  Camera c;
  c.id = "fe";
  c.width = 1280;
  c.height = 1024;
  c.model = CameraModel::kFisheyeEquidistant;
  c.params = Intrinsics{470.3, 470.5, 639.7, 524.4, -0.0132, -0.0099, 0.0121, -0.0045, 0.0};
  return c;
}

class CameraModelTest : public ::testing::TestWithParam<int> {
 protected:
  Camera cam() const { return GetParam() == 0 ? RadTanCamera() : FisheyeCamera(); }
};

TEST_P(CameraModelTest, AnalyticJacobianMatchesCentralDifferences) {
  const Camera c = cam();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.6, 0.6), z(0.4, 3.0);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> J;
    ASSERT_TRUE(ProjectWithJacobian(c, p, &uv, &J));
    Eigen::Vector2d uv2;
    ASSERT_TRUE(Project(c, p, &uv2));
    EXPECT_NEAR((uv - uv2).norm(), 0.0, 1e-12);
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      Eigen::Vector3d pp = p, pm = p;
      pp[k] += h;
      pm[k] -= h;
      Eigen::Vector2d a, b;
      ASSERT_TRUE(Project(c, pp, &a));
      ASSERT_TRUE(Project(c, pm, &b));
      const Eigen::Vector2d numeric = (a - b) / (2 * h);
      EXPECT_NEAR((J.col(k) - numeric).norm(), 0.0, 1e-4 * std::max(1.0, numeric.norm()))
          << "point " << p.transpose() << " column " << k;
    }
  }
}

TEST_P(CameraModelTest, UnprojectInvertsProject) {
  // Rays up to 60 deg (radtan) / 86 deg (fisheye, within its monotonic range) off the axis project
  // and come back.
  const Camera c = cam();
  const bool fisheye = c.model == CameraModel::kFisheyeEquidistant;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const double theta = u(rng) * (fisheye ? 1.5 : 1.05), phi = u(rng) * 2 * M_PI;
    const Eigen::Vector3d dir(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
    Eigen::Vector2d px;
    if (fisheye) {
      // ProjectPoint needs z > 0; the fisheye formula depends only on the angle theta.
      const double* k = c.params.data() + 4;
      const double t2 = theta * theta;
      const double td = theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))));
      px = Eigen::Vector2d(c.fx() * td * std::cos(phi) + c.cx(),
                           c.fy() * td * std::sin(phi) + c.cy());
    } else {
      ASSERT_TRUE(Project(c, dir, &px));
    }
    Eigen::Vector3d ray;
    ASSERT_TRUE(UnprojectRay(c, px, &ray)) << "theta " << theta;
    EXPECT_NEAR((ray - dir).norm(), 0.0, 1e-9) << "theta " << theta;
    if (dir.z() > 0.05) {
      Eigen::Vector2d xy, back;
      ASSERT_TRUE(Unproject(c, px, &xy));
      ASSERT_TRUE(Project(c, Eigen::Vector3d(xy.x(), xy.y(), 1.0), &back));
      EXPECT_NEAR((back - px).norm(), 0.0, 1e-6);
    }
  }
}

TEST(CameraModel, UnprojectRejectsPixelsOutsideTheFisheyeImageCircle) {
  // theta_d(theta) of this lens peaks near 1.46: the image corner (r_d ~ 1.63) has no ray.
  Camera c = FisheyeCamera();
  Eigen::Vector3d ray;
  EXPECT_FALSE(UnprojectRay(c, Eigen::Vector2d(0.0, 1023.0), &ray));
}

INSTANTIATE_TEST_SUITE_P(Models, CameraModelTest, ::testing::Values(0, 1));

TEST(CameraModel, PointBehindCameraDoesNotProject) {
  Eigen::Vector2d uv;
  EXPECT_FALSE(Project(RadTanCamera(), Eigen::Vector3d(0.1, 0.0, -1.0), &uv));
  EXPECT_FALSE(Project(FisheyeCamera(), Eigen::Vector3d(0.1, 0.0, 0.0), &uv));
}

TEST(CameraModel, FisheyeMatchesEquidistantFormula) {
  // theta_d = theta (1 + k1 theta^2 + ...), pixel radius = f * theta_d for fx = fy.
  Camera c = FisheyeCamera();
  c.params[1] = c.params[0];
  const double theta = 0.9;
  const Eigen::Vector3d p(std::sin(theta), 0.0, std::cos(theta));
  Eigen::Vector2d uv;
  ASSERT_TRUE(Project(c, p, &uv));
  const double* k = c.params.data() + 4;
  const double t2 = theta * theta;
  const double theta_d =
      theta * (1 + k[0] * t2 + k[1] * t2 * t2 + k[2] * t2 * t2 * t2 + k[3] * t2 * t2 * t2 * t2);
  EXPECT_NEAR(uv.x() - c.cx(), c.fx() * theta_d, 1e-9);
  EXPECT_NEAR(uv.y() - c.cy(), 0.0, 1e-12);
}

TEST(CameraModel, CheckRejectsBadIntrinsics) {
  Camera c = RadTanCamera();
  std::string why;
  EXPECT_TRUE(c.Check(&why)) << why;
  c.params[0] = -1.0;
  EXPECT_FALSE(c.Check(&why));
  EXPECT_NE(why.find("focal"), std::string::npos);
  c = FisheyeCamera();
  c.params[8] = 0.1;  // fisheye has only 4 coefficients
  EXPECT_FALSE(c.Check(&why));
  EXPECT_EQ(CameraModelFromName("fisheye-equidistant"), CameraModel::kFisheyeEquidistant);
  EXPECT_FALSE(CameraModelFromName("kannala").has_value());
}

TEST(Rigid, ComposeAndInverse) {
  const Rigid3d a_from_b =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.3, -0.2, 1.1), Eigen::Vector3d(0.5, -1.0, 2.0));
  const Rigid3d b_from_c =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(-0.7, 0.4, 0.1), Eigen::Vector3d(-0.2, 0.3, 0.9));
  const Eigen::Vector3d p_c(0.1, 0.2, 0.3);
  EXPECT_NEAR(((a_from_b * b_from_c) * p_c - a_from_b * (b_from_c * p_c)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((a_from_b.Inverse() * (a_from_b * p_c) - p_c).norm(), 0.0, 1e-12);
  EXPECT_NEAR(RotationAngleBetween(a_from_b, a_from_b), 0.0, 1e-7);
  EXPECT_NEAR(RotationAngleBetween(Rigid3d(), Rigid3d::FromAngleAxis({0, 0, 0.5}, {0, 0, 0})), 0.5,
              1e-12);
  EXPECT_GE(CanonicalQuaternion(Eigen::Quaterniond(-0.5, 0.5, 0.5, 0.5)).w(), 0.0);
}

TEST(Rigid, MarkerCornersInDetectionOrder) {
  const auto c = MarkerCorners(0.04);
  EXPECT_EQ(c[0], Eigen::Vector3d(-0.02, 0.02, 0));
  EXPECT_EQ(c[1], Eigen::Vector3d(0.02, 0.02, 0));
  EXPECT_EQ(c[2], Eigen::Vector3d(0.02, -0.02, 0));
  EXPECT_EQ(c[3], Eigen::Vector3d(-0.02, -0.02, 0));
}

TEST(Horn, RecoversKnownTransformAndRejectsDegenerate) {
  const Rigid3d b_from_a =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.2, 0.9, -0.4), Eigen::Vector3d(1.0, 2.0, -0.5));
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < 20; ++i) {
    a.emplace_back(n(rng), n(rng), n(rng));
    b.push_back(b_from_a * a.back());
  }
  auto s = AlignPoints(a, b);
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(s->rms, 0.0, 1e-9);
  EXPECT_NEAR((s->b_from_a.translation - b_from_a.translation).norm(), 0.0, 1e-9);
  EXPECT_NEAR(RotationAngleBetween(s->b_from_a, b_from_a), 0.0, 1e-7);
  // With scale: a scaled copy is recovered with its scale.
  for (auto& p : b) p *= 1.5;
  auto ss = AlignPoints(a, b, true);
  ASSERT_TRUE(ss.has_value());
  EXPECT_NEAR(ss->scale, 1.5, 1e-9);
  // Collinear points are rejected.
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  EXPECT_FALSE(AlignPoints(line, line).has_value());
  // Also on a line in no axis direction, away from the origin, and when all points coincide.
  std::vector<Eigen::Vector3d> skew, same(4, Eigen::Vector3d(0.5, -2.0, 7.0));
  for (int i = 0; i < 5; ++i)
    skew.push_back(Eigen::Vector3d(1, 2, 3) + 0.7 * i * Eigen::Vector3d(0.3, -0.2, 0.9));
  EXPECT_FALSE(AlignPoints(skew, skew).has_value());
  EXPECT_FALSE(AlignPoints(same, same).has_value());
  // A thin triangle (1 mm off a 2 m line) still fixes the rotation.
  std::vector<Eigen::Vector3d> thin = {{0, 0, 0}, {1, 0.001, 0}, {2, 0, 0}};
  std::vector<Eigen::Vector3d> thin_b;
  for (const auto& p : thin) thin_b.push_back(b_from_a * p);
  auto t = AlignPoints(thin, thin_b);
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR(RotationAngleBetween(t->b_from_a, b_from_a), 0.0, 1e-6);
}

}  // namespace
}  // namespace mct
