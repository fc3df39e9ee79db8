// Cross-camera transfer error and trajectory reprojection (core/evaluation/transfer.h) on a
// synthetic rig with exact corners: ~0 px when the calibration is the truth, large for the pairs
// of a camera whose extrinsics are perturbed, unchanged for the others.
#include "core/evaluation/transfer.h"

#include <random>

#include <gtest/gtest.h>

namespace mct {
namespace {

// world_from_camera of a camera at `eye` looking at `target` (z forward, y down-ish).
Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return Rigid3d::FromMatrix(R, eye);
}

Camera MakeCamera(const std::string& id, CameraModel model) {
  Camera c;
  c.id = id;
  c.width = 1280;
  c.height = 720;
  c.model = model;
  if (model == CameraModel::kPinholeRadTan)
    c.params = {800, 805, 640, 360, -0.2, 0.05, 0.001, -0.001, 0.0};
  else
    c.params = {450, 450, 640, 360, -0.01, 0.005, 0.0, 0.0, 0.0};
  return c;
}

struct Scene {
  Calibration calibration;
  DetectionSession session;
  std::vector<TrajectoryRow> trajectory;
};

// Three cameras around the origin, a 2x3 board of 5 cm markers tumbling near the origin.
Scene MakeScene(double noise_px, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene s;
  const std::vector<Rigid3d> world_from_cam = {LookAt({0.0, -0.3, -1.2}, {0, 0, 0}),
                                               LookAt({0.9, -0.3, -0.9}, {0, 0, 0}),
                                               LookAt({-0.9, -0.2, -0.8}, {0, 0, 0})};
  const CameraModel models[] = {CameraModel::kPinholeRadTan, CameraModel::kPinholeRadTan,
                                CameraModel::kFisheyeEquidistant};
  s.calibration.reference_camera = "cam0";
  for (int i = 0; i < 3; ++i) {
    const Camera cam = MakeCamera("cam" + std::to_string(i), models[i]);
    s.calibration.cameras.push_back({cam, world_from_cam[0].Inverse() * world_from_cam[i]});
    s.session.cameras.push_back(cam);
  }
  RigidObject obj;
  obj.id = "board";
  obj.reference_marker = 0;
  for (int id = 0; id < 6; ++id)
    obj.markers.push_back(
        {id, 0.05,
         Rigid3d(Eigen::Quaterniond::Identity(), {0.08 * (id % 2), -0.08 * (id / 2), 0.0})});
  s.calibration.objects.push_back(obj);
  s.session.marker_size = 0.05;
  const auto corners = MarkerCorners(0.05);
  for (int f = 0; f < 40; ++f) {
    // Board faces roughly towards -z (the cameras) with a random tilt of up to ~35 deg.
    const Eigen::Vector3d aa = Eigen::Vector3d(M_PI + 0.5 * u(rng), 0.5 * u(rng), 0.3 * u(rng));
    const Rigid3d world_from_obj =
        Rigid3d::FromAngleAxis(aa, {0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)});
    FrameSet fs;
    fs.frame = f;
    fs.cameras.resize(3);
    for (int i = 0; i < 3; ++i) {
      const Rigid3d cam_from_obj = world_from_cam[i].Inverse() * world_from_obj;
      for (const auto& m : obj.markers) {
        MarkerObservation o;
        o.id = m.id;
        bool visible =
            (cam_from_obj.rotation * m.object_from_marker.rotation * Eigen::Vector3d::UnitZ())
                .dot(cam_from_obj * m.object_from_marker.translation) < 0.0;
        for (int k = 0; k < 4 && visible; ++k) {
          visible = Project(s.session.cameras[i],
                            cam_from_obj * (m.object_from_marker * corners[k]), &o.corners[k]);
          o.corners[k] += Eigen::Vector2d(noise(rng), noise(rng));
        }
        if (visible) fs.cameras[i].push_back(o);
      }
    }
    s.session.frames.push_back(fs);
    TrajectoryRow row;
    row.frame = f;
    row.object = "board";
    row.rig_from_object = world_from_cam[0].Inverse() * world_from_obj;
    s.trajectory.push_back(row);
  }
  return s;
}

TEST(RealdataTransfer, ExactCornersOfTheTrueRigGiveZero) {
  const Scene s = MakeScene(0.0, 1);
  auto r = CrossCameraTransferError(s.calibration, s.session, TransferOptions{});
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->frame_sets, 40);
  EXPECT_EQ(r->per_pair.size(), 6u);  // every ordered pair of 3 cameras
  EXPECT_GT(r->corners, 40 * 6 * 6 * 4 / 2);
  EXPECT_LT(r->all.max_px, 1e-6);
  EXPECT_LT(r->source_fit.max_px, 1e-6);
  EXPECT_EQ(r->source_poses_rejected, 0);
}

TEST(RealdataTransfer, PerturbedCameraRaisesOnlyItsPairs) {
  Scene s = MakeScene(0.0, 2);
  // 0.5 deg about the camera's own y axis and 5 mm: a few px at 1 m with f = 450..800.
  Rigid3d& r2 = s.calibration.cameras[2].rig_from_camera;
  r2 = r2 * Rigid3d::FromAngleAxis({0.0, 0.5 * M_PI / 180.0, 0.0}, {0.005, 0.0, 0.0});
  auto r = CrossCameraTransferError(s.calibration, s.session, TransferOptions{});
  ASSERT_TRUE(r.ok()) << r.error().message;
  for (const auto& [key, p] : r->per_pair) {
    const bool involves_cam2 = key.first == "cam2" || key.second == "cam2";
    if (involves_cam2)
      EXPECT_GT(p.median_px, 2.0) << key.first << "->" << key.second;
    else
      EXPECT_LT(p.max_px, 1e-6) << key.first << "->" << key.second;
  }
  EXPECT_GT(r->median_px, 1.0);
  EXPECT_LT(r->source_fit.max_px, 1e-6);  // each camera alone still fits perfectly
}

TEST(RealdataTransfer, NoiseGivesSubPixelErrorAndStatsAreOrdered) {
  const Scene s = MakeScene(0.3, 3);
  auto r = CrossCameraTransferError(s.calibration, s.session, TransferOptions{});
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_GT(r->median_px, 0.1);
  EXPECT_LT(r->median_px, 1.5);
  EXPECT_LE(r->median_px, r->p90_px);
  EXPECT_LE(r->p90_px, r->all.max_px);
  EXPECT_NEAR(r->source_fit.median_px, 0.3, 0.15);  // RMS of 2-D noise of 0.3 px per axis ~ 0.4
}

TEST(RealdataTransfer, MarkerFilterAndUnknownMarkers) {
  Scene s = MakeScene(0.0, 4);
  for (auto& fs : s.session.frames)  // a spurious detection, not in the layout
    fs.cameras[0].push_back(MarkerObservation{77,
                                              {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
                                               Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()}});
  TransferOptions o;
  auto all = CrossCameraTransferError(s.calibration, s.session, o);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->detections_ignored, 40);
  o.marker_ids = {0, 1};
  auto some = CrossCameraTransferError(s.calibration, s.session, o);
  ASSERT_TRUE(some.ok());
  EXPECT_LT(some->corners, all->corners / 2);
  EXPECT_LT(some->all.max_px, 1e-6);
}

TEST(RealdataTransfer, UnknownCameraIsAnError) {
  Scene s = MakeScene(0.0, 5);
  s.session.cameras[1].id = "camX";
  auto r = CrossCameraTransferError(s.calibration, s.session, TransferOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("camX"), std::string::npos);
  TransferOptions bad;
  bad.min_source_markers = 0;
  EXPECT_FALSE(
      CrossCameraTransferError(MakeScene(0, 5).calibration, MakeScene(0, 5).session, bad).ok());
}

TEST(RealdataTransfer, ReprojectTrajectoryExactAndPerturbed) {
  Scene s = MakeScene(0.0, 6);
  auto r = ReprojectTrajectory(s.calibration, s.trajectory, s.session);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->frames, 40);
  EXPECT_EQ(r->per_camera.size(), 3u);
  EXPECT_LT(r->all.max_px, 1e-6);
  s.calibration.cameras[1].rig_from_camera.translation.x() += 0.01;
  auto p = ReprojectTrajectory(s.calibration, s.trajectory, s.session);
  ASSERT_TRUE(p.ok());
  EXPECT_LT(p->per_camera.at("cam0").max_px, 1e-6);
  EXPECT_GT(p->per_camera.at("cam1").median_px, 3.0);
}

TEST(RealdataTransfer, Flatness) {
  RigidObject obj = MakeScene(0.0, 7).calibration.objects[0];
  EXPECT_LT(MaxCentreDistanceFromPlane(obj), 1e-12);
  // Tilt the whole layout: still flat.
  for (auto& m : obj.markers)
    m.object_from_marker =
        Rigid3d::FromAngleAxis({0.3, -0.2, 0.1}, {0.01, 0.0, 0.0}) * m.object_from_marker;
  EXPECT_LT(MaxCentreDistanceFromPlane(obj), 1e-12);
  // A 4 mm bump in the middle row of the 2x3 grid: the least-squares plane rises by d/6 and tilts
  // by d/6 over the half pitch, so the bumped centre is left at 2d/3 (tilt is tiny: ~orthogonal).
  obj.markers[3].object_from_marker.translation +=
      obj.markers[3].object_from_marker.rotation * Eigen::Vector3d(0, 0, 0.004);
  EXPECT_NEAR(MaxCentreDistanceFromPlane(obj), 0.004 * 2.0 / 3.0, 1e-5);
}

TEST(RealdataTransfer, PixelStats) {
  const PixelErrorStats s = ComputePixelErrorStats({4, 1, 3, 2, 10, 5, 6, 7, 8, 9});
  EXPECT_EQ(s.count, 10);
  EXPECT_DOUBLE_EQ(s.median_px, 5.5);
  EXPECT_DOUBLE_EQ(s.p90_px, 9.0);
  EXPECT_DOUBLE_EQ(s.mean_px, 5.5);
  EXPECT_DOUBLE_EQ(s.max_px, 10.0);
  EXPECT_EQ(ComputePixelErrorStats({}).count, 0);
}

}  // namespace
}  // namespace mct
