// How well a frame's own corners determine its rotation (mapping::PoseRotationStdDeg), and the
// mapper dropping frames whose rotation is undetermined (MapperOptions::max_frame_rotation_std_deg)
// instead of outputting them (one camera seeing small near-frontal coplanar markers: 10 deg off).
#include <cmath>

#include <gtest/gtest.h>

#include "core/geometry/calibration.h"
#include "core/mapping/frame_poses.h"
#include "core/mapping/mapper.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

// A 4 cm marker 1.3 m in front of the reference camera, facing it (the paper rig's far radius).
struct View {
  Camera camera;
  std::array<Eigen::Vector2d, 4> observed;
  mapping::PoseObservation Observation(const Rigid3d& camera_from_rig) const {
    mapping::PoseObservation o;
    o.camera = &camera;
    o.camera_from_target = camera_from_rig;
    o.R_ct = camera_from_rig.rotation.toRotationMatrix();
    const auto corners = MarkerCorners(0.04);
    for (int l = 0; l < 4; ++l) o.points[l] = corners[l];
    o.observed = &observed;
    return o;
  }
};

TEST(MappingObservability, OneFrontalSmallMarkerLeavesTheRotationUndetermined) {
  synth::MappingSynthOptions so;
  so.num_cameras = 3;
  const auto synth = synth::MakeMappingSynth(so);
  View v{synth.session.cameras[0], {}};
  // Object frame = marker frame, rotated to face the camera, 1.3 m along its axis.
  const Rigid3d rig_from_object(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d(0.0, 0.0, 1.3));
  const std::vector<mapping::PoseObservation> one = {v.Observation(Rigid3d())};
  const double sd1 = mapping::PoseRotationStdDeg(one, rig_from_object, 0.1);
  const double sd2 = mapping::PoseRotationStdDeg(one, rig_from_object, 0.2);
  EXPECT_GT(sd1, 1.0);                      // a few degrees per 0.1 px of corner noise
  EXPECT_NEAR(sd2, 2.0 * sd1, 1e-9 * sd1);  // linear in the corner noise
  // A second camera 60 deg to the side determines it (the flip check's multi-camera case).
  const Rigid3d camera2_from_rig =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 3.0, Eigen::Vector3d::UnitY())),
              Eigen::Vector3d::Zero()) *
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.0, 0.0, -1.3));
  const Rigid3d camera2 =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 1.3)) * camera2_from_rig;
  const std::vector<mapping::PoseObservation> two = {v.Observation(Rigid3d()),
                                                     v.Observation(camera2)};
  EXPECT_LT(mapping::PoseRotationStdDeg(two, rig_from_object, 0.1), 0.3 * sd1);
}

TEST(MappingObservability, MapperDropsUndeterminedFramesAndCountsThem) {
  synth::MappingSynthOptions so;
  so.num_cameras = 3;
  so.num_frames = 40;
  const auto synth = synth::MakeMappingSynth(so);
  MapperOptions keep_all;
  keep_all.max_frame_rotation_std_deg = 0.0;
  const auto all = RunMapper(synth.session, keep_all);
  ASSERT_TRUE(all.ok());
  const int posed = all->summary.frames_posed;
  ASSERT_GT(posed, 30);
  const char* reason = "frame: rotation not determined by its own corners (dropped)";
  EXPECT_EQ(all->summary.skipped.count(reason), 0u);
  // A bound below any real frame's uncertainty drops every frame, and says so.
  MapperOptions strict;
  strict.max_frame_rotation_std_deg = 1e-6;
  const auto none = RunMapper(synth.session, strict);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->summary.frames_posed, 0);
  EXPECT_TRUE(none->trajectory.empty());
  ASSERT_EQ(none->summary.skipped.count(reason), 1u);
  EXPECT_EQ(none->summary.skipped.at(reason), posed);
  // The default keeps these well-observed frames (several cameras, 0.2 px).
  const auto def = RunMapper(synth.session, MapperOptions{});
  ASSERT_TRUE(def.ok());
  EXPECT_EQ(def->summary.frames_posed, posed);
}

}  // namespace
}  // namespace mct
