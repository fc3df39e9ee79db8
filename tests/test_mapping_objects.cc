// Several objects in one session (multi_object.h): two mapped together, a third added to the
// installed calibration with the rig held fixed, all three tracked by MultiObjectTracker from
// the merged calibration; refusals of overlapping, non-rigid, too small and unseen objects.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "core/mapping/multi_object.h"
#include "core/tracking/multi_tracker.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

using synth::CompareObjectWithTruth;
using synth::MakeMappingSynth;
using synth::MappingSynth;
using synth::MappingSynthOptions;

MappingSynth Session(int objects) {
  MappingSynthOptions o;
  o.num_objects = objects;
  return MakeMappingSynth(o);
}

std::vector<ObjectMarkers> Parse(const std::string& text) {
  auto p = ParseObjectMarkers(text);
  EXPECT_TRUE(p.ok()) << p.error().message;
  return p.ok() ? *p : std::vector<ObjectMarkers>{};
}

// The single-object bounds of test_mapping.cc's ExpectAccurate (5 cameras, 0.2 px): cameras
// < 1 mm, marker corners < 0.2 mm, poses < 0.3 mm / 0.15 deg mean, < 1 deg max.
void ExpectObjectAccurate(const MappingSynth& s, const MapperResult& r, int object) {
  const auto e = CompareObjectWithTruth(s, r, object);
  SCOPED_TRACE("object " + s.truth.objects[object].id);
  EXPECT_GT(e.frames_compared, 100);
  EXPECT_LT(e.camera_max_m, 1e-3);
  EXPECT_LT(e.marker_max_m, 0.2e-3);
  EXPECT_LT(e.pose_mean_m, 0.3e-3);
  EXPECT_LT(e.pose_mean_deg, 0.15);
  EXPECT_LT(e.pose_max_deg, 1.0);
  std::printf("%s: cams %.3f mm, markers %.3f mm, poses %.3f mm %.3f deg (max %.3f), %d frames\n",
              s.truth.objects[object].id.c_str(), 1e3 * e.camera_max_m, 1e3 * e.marker_max_m,
              1e3 * e.pose_mean_m, e.pose_mean_deg, e.pose_max_deg, e.frames_compared);
}

TEST(MappingObjects, TwoObjectsListedEachWithinTheSingleObjectBounds) {
  const MappingSynth s = Session(2);
  MultiObjectOptions o;
  o.objects = Parse("object:0-7,tool1:10-17");
  // The response each camera's corners were made with goes into the calibration (the corners
  // are used as they are).
  DetectionSession session = s.session;
  session.response_gamma = {1.0, 2.2, 1.0, 1.0, 1.5};
  auto r = RunMultiObjectMapper(session, o);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const MapperResult& res = r->result;
  ASSERT_EQ(res.calibration.objects.size(), 2u);
  ASSERT_EQ(res.calibration.cameras.size(), 5u);
  for (size_t c = 0; c < 5; ++c) {
    EXPECT_EQ(res.calibration.cameras[c].camera.id, session.cameras[c].id);
    EXPECT_EQ(res.calibration.cameras[c].response_gamma, session.response_gamma[c]);
  }
  for (const auto& obj : res.calibration.objects) EXPECT_EQ(obj.markers.size(), 8u);
  EXPECT_EQ(res.calibration.objects[1].reference_marker, 10);
  ExpectObjectAccurate(s, res, 0);
  ExpectObjectAccurate(s, res, 1);
  EXPECT_LT(res.summary.final_rms_px, 0.4);
  std::printf("joint: rms %.3f -> %.3f px, %d it, init %.3f s, solve %.3f s\n",
              res.summary.initial_rms_px, res.summary.final_rms_px, res.summary.iterations,
              res.summary.init_seconds, res.summary.solve_seconds);
}

// tool1 never seen by the reference camera cam0: its rig is joined through the camera that sees
// it most among those already placed. Fewer detections: the fixed pose bound has no margin here
// (object 0 mapped alone from these detections, tool1's removed: 0.336 mm mean, above the
// 0.3 mm bound), so each object is held to what the one-object mapper makes of the same data.
TEST(MappingObjects, ObjectUnseenByTheReferenceCameraJoinedThroughAnother) {
  MappingSynth s = Session(2);
  for (FrameSet& fs : s.session.frames) {
    auto& cam0 = fs.cameras[0];
    cam0.erase(std::remove_if(cam0.begin(), cam0.end(),
                              [](const MarkerObservation& o) { return o.id >= 10; }),
               cam0.end());
  }
  MultiObjectOptions o;
  o.objects = Parse("object:0-7,tool1:10-17");
  auto r = RunMultiObjectMapper(s.session, o);
  ASSERT_TRUE(r.ok()) << r.error().message;
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE(o.objects[k].id);
    // The object alone: its detections only (tool1 from cam1, which sees it).
    MappingSynth alone = s;
    for (FrameSet& fs : alone.session.frames)
      for (auto& cam : fs.cameras)
        cam.erase(
            std::remove_if(cam.begin(), cam.end(),
                           [&](const MarkerObservation& m) { return (m.id >= 10) != (k == 1); }),
            cam.end());
    MapperOptions mo;
    mo.object_id = o.objects[k].id;
    mo.allow_unmapped_cameras = true;
    if (k == 1) mo.reference_camera = "cam1";
    auto base = RunMapper(alone.session, mo);
    ASSERT_TRUE(base.ok()) << base.error().message;
    if (k == 1) {  // its rig frame is cam1's: into cam0's through cam1's true pose
      const Rigid3d rig_from_cam1 = s.truth.cameras[1].rig_from_camera;
      for (auto& row : base->trajectory) row.rig_from_object = rig_from_cam1 * row.rig_from_object;
    }
    const auto e = CompareObjectWithTruth(s, r->result, k);
    const auto b = CompareObjectWithTruth(s, *base, k);
    std::printf(
        "%s: joint markers %.3f mm, poses %.3f mm %.3f deg; alone %.3f mm, %.3f mm %.3f deg\n",
        o.objects[k].id.c_str(), 1e3 * e.marker_max_m, 1e3 * e.pose_mean_m, e.pose_mean_deg,
        1e3 * b.marker_max_m, 1e3 * b.pose_mean_m, b.pose_mean_deg);
    EXPECT_LT(e.marker_max_m, 0.2e-3);
    EXPECT_LT(e.camera_max_m, 1e-3);
    EXPECT_LT(e.pose_max_deg, 1.0);
    EXPECT_LT(e.pose_mean_deg, 1.1 * b.pose_mean_deg);
    // tool1's positions reach cam0's frame through the estimated cam1 (0.30 mm off here), the
    // alone run's through the true one: only object 0's are comparable.
    EXPECT_LT(e.pose_mean_m, k == 0 ? 1.1 * b.pose_mean_m : 0.5e-3);
  }
}

TEST(MappingObjects, MarkersGroupedAutomaticallyByRigidMotion) {
  const MappingSynth s = Session(2);
  std::vector<std::string> warnings;
  auto groups = GroupRigidMarkers(s.session, {}, 2.0, &warnings);
  ASSERT_TRUE(groups.ok()) << groups.error().message;
  ASSERT_EQ(groups->size(), 2u);
  EXPECT_EQ((*groups)[0].markers, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
  EXPECT_EQ((*groups)[1].markers, (std::vector<int>{10, 11, 12, 13, 14, 15, 16, 17}));
  // And the mapper without a list maps them as object1 / object2.
  auto r = RunMultiObjectMapper(s.session, {});
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->result.calibration.objects.size(), 2u);
  EXPECT_EQ(r->result.calibration.objects[1].id, "object2");
  // One object of a single-object session: the grouping finds exactly it.
  auto one = GroupRigidMarkers(Session(1).session, {}, 2.0, nullptr);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->size(), 1u);
}

// The automatic grouping must not split one rigid object: every measured pair of single-object
// sessions (5 and 3 cameras, fisheye, small 2 cm markers at 0.3 px) is judged rigid, so
// recalibrate keeps its single-object path on them.
TEST(MappingObjects, SingleObjectSessionsHaveOnlyRigidPairs) {
  std::vector<MappingSynthOptions> cases(4);
  cases[1].num_cameras = 3;
  cases[2].model = CameraModel::kFisheyeEquidistant;
  cases[2].focal = 300.0;
  cases[3].marker_size = 0.02;
  cases[3].noise_px = 0.3;
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    auto pairs = MeasurePairRigidity(MakeMappingSynth(cases[i]).session, {}, 2.0);
    ASSERT_TRUE(pairs.ok());
    EXPECT_GT(pairs->size(), 8u);
    double worst = 0.0, worst_rotation = 0.0;
    for (const auto& p : *pairs) {
      worst_rotation = std::max(worst_rotation, p.rotation_noise_ratio);
      EXPECT_TRUE(p.rigid) << p.a << "-" << p.b << ": " << 1e3 * p.distance_mad_m << " mm of "
                           << 1e3 * p.tolerance_m << ", " << p.rotation_mad_deg << " deg, "
                           << p.rotation_noise_ratio << " of the noise";
      worst = std::max(worst, p.distance_mad_m / p.tolerance_m);
    }
    std::printf(
        "case %zu: %zu pairs, worst distance MAD %.2f of the tolerance, worst relative rotation "
        "%.2f of its noise\n",
        i, pairs->size(), worst, worst_rotation);
  }
}

// A marker whose centre stays rigid with the object but which turns about its own normal (a
// knob): the distances of its pairs hold, their relative rotations do not. Its pairs must be
// judged loose by the rotation test alone, and the grouping must leave it out of the object.
TEST(MappingObjects, AMarkerTurningInPlaceIsNotRigid) {
  MappingSynthOptions o;
  o.spinning_marker = 3;
  o.spin_deg = 20.0;
  auto pairs = MeasurePairRigidity(MakeMappingSynth(o).session, {}, 2.0);
  ASSERT_TRUE(pairs.ok());
  int spinning = 0, others = 0;
  double lowest = 1e9;
  for (const auto& p : *pairs) {
    SCOPED_TRACE(std::to_string(p.a) + "-" + std::to_string(p.b));
    EXPECT_LT(p.distance_mad_m, p.tolerance_m);  // the centre does not move
    if (p.a == 3 || p.b == 3) {
      ++spinning;
      EXPECT_FALSE(p.rigid) << p.rotation_noise_ratio << " of the noise";
      EXPECT_GT(p.rotation_noise_ratio, 3.0);
      lowest = std::min(lowest, p.rotation_noise_ratio);
    } else {
      ++others;
      EXPECT_TRUE(p.rigid) << p.rotation_noise_ratio << " of the noise";
    }
  }
  EXPECT_GE(spinning, 2);
  EXPECT_GE(others, 8);
  std::printf("marker 3 turning +-20 deg: %d pairs, the lowest at %.1f times the noise\n", spinning,
              lowest);
  std::vector<std::string> warnings;
  auto groups = GroupRigidMarkers(MakeMappingSynth(o).session, {}, 2.0, &warnings);
  ASSERT_TRUE(groups.ok()) << groups.error().message;
  ASSERT_EQ(groups->size(), 1u);
  EXPECT_EQ((*groups)[0].markers, (std::vector<int>{0, 1, 2, 4, 5, 6, 7}));
}

// Between two groups the images decide: a loose pair seen in few images that rigid pairs with
// more images outweigh does not separate them (the rendered 2 cm prism's adjacent faces, split
// into 3 objects before), one rigid pair of two objects that moved alike for a while does not
// join them when loose pairs have more images.
TEST(MappingObjects, LoosePairsSeparateGroupsOnlyWhenTheyOutweighTheRigidOnes) {
  auto pair = [](int a, int b, int images, bool rigid) {
    PairRigidity p;
    p.a = a, p.b = b, p.images = images, p.rigid = rigid;
    p.tolerance_m = 0.02, p.distance_mad_m = rigid ? 0.001 : 0.03;
    return p;
  };
  const std::vector<PairRigidity> one_object = {pair(0, 1, 133, true), pair(2, 3, 232, true),
                                                pair(0, 2, 11, false), pair(0, 3, 7, true),
                                                pair(1, 2, 15, true),  pair(1, 3, 17, true)};
  EXPECT_TRUE(SeparatingLoosePairs(one_object).empty());
  const std::vector<PairRigidity> two_objects = {pair(0, 1, 133, true), pair(2, 3, 232, true),
                                                 pair(0, 2, 40, false), pair(1, 3, 12, true),
                                                 pair(1, 2, 30, false)};
  const auto apart = SeparatingLoosePairs(two_objects);
  ASSERT_EQ(apart.size(), 2u);
  EXPECT_EQ(apart[0].a, 0);
  EXPECT_EQ(apart[0].b, 2);
  // Without the rigid pairs across, any loose pair keeps the groups apart.
  EXPECT_EQ(SeparatingLoosePairs({pair(0, 1, 50, true), pair(2, 3, 50, true), pair(1, 2, 5, false)})
                .size(),
            1u);
}

TEST(MappingObjects, ListedMarkersThatDoNotMoveTogetherAreRefused) {
  const MappingSynth s = Session(2);
  MultiObjectOptions o;
  o.objects = Parse("tool:0-7,10-17");
  auto r = RunMultiObjectMapper(s.session, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("of object tool do not move rigidly together"),
            std::string::npos)
      << r.error().message;
}

TEST(MappingObjects, ObjectListRefusals) {
  auto twice = ParseObjectMarkers("a:0-7,b:7-9");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.error().message.find("marker 7 is listed on both a and b"), std::string::npos)
      << twice.error().message;
  auto one = ParseObjectMarkers("a:0-7,b:9");
  ASSERT_FALSE(one.ok());
  EXPECT_NE(one.error().message.find("b lists fewer than 2 markers"), std::string::npos);
  EXPECT_FALSE(ParseObjectMarkers("0-7").ok());
  EXPECT_FALSE(ParseObjectMarkers("a:x").ok());
  EXPECT_FALSE(ParseObjectMarkers("a:0-3,a:4-5").ok());
  auto cont = ParseObjectMarkers("a:0-3,5,b:10-11");
  ASSERT_TRUE(cont.ok());
  EXPECT_EQ((*cont)[0].markers, (std::vector<int>{0, 1, 2, 3, 5}));

  const MappingSynth s = Session(1);
  MultiObjectOptions o;
  o.objects = Parse("object:0-7,ghost:30-33");
  auto unseen = RunMultiObjectMapper(s.session, o);
  ASSERT_FALSE(unseen.ok());
  EXPECT_NE(unseen.error().message.find("ghost (markers 30,31,32,33) is never seen"),
            std::string::npos)
      << unseen.error().message;
  // Two listed, one of them seen: one marker mapped is no object.
  o.objects = Parse("object:0-6,lone:7,30");
  auto lone = RunMultiObjectMapper(s.session, o);
  ASSERT_FALSE(lone.ok());
  EXPECT_NE(lone.error().message.find("object lone has 1 mapped marker(s) of [7,30]"),
            std::string::npos)
      << lone.error().message;
}

// The rig (cameras + object + tool1) from a 2-object recalibration; tool2 added from a session
// where all three move; then the merged calibration tracks all three.
TEST(MappingObjects, ThirdObjectAddedWithTheRigFixedAndAllThreeTracked) {
  const MappingSynth s = Session(3);
  MultiObjectOptions o;
  o.objects = Parse("object:0-7,tool1:10-17");
  auto installed = RunMultiObjectMapper(s.session, o);
  ASSERT_TRUE(installed.ok()) << installed.error().message;
  const Calibration& rig = installed->result.calibration;

  AddObjectOptions a;
  a.id = "tool2";
  a.markers = {5, 20, 21};
  auto clash = AddObjectToCalibration(s.session, rig, a);
  ASSERT_FALSE(clash.ok());
  EXPECT_NE(clash.error().message.find("marker 5 is on both object (installed) and tool2"),
            std::string::npos)
      << clash.error().message;
  a.markers = {40, 41};
  auto unseen = AddObjectToCalibration(s.session, rig, a);
  ASSERT_FALSE(unseen.ok());
  EXPECT_NE(unseen.error().message.find("never seen"), std::string::npos);
  a.markers = {20};
  EXPECT_FALSE(AddObjectToCalibration(s.session, rig, a).ok());

  a.markers.clear();  // every marker on no installed object: 20-27
  auto added = AddObjectToCalibration(s.session, rig, a);
  ASSERT_TRUE(added.ok()) << added.error().message;
  const Calibration& merged = added->result.calibration;
  ASSERT_EQ(merged.objects.size(), 3u);
  EXPECT_EQ(merged.objects[2].id, "tool2");
  EXPECT_EQ(merged.objects[2].markers.size(), 8u);
  for (size_t c = 0; c < rig.cameras.size(); ++c) {  // held fixed: bit for bit
    EXPECT_EQ(merged.cameras[c].rig_from_camera.translation,
              rig.cameras[c].rig_from_camera.translation);
    EXPECT_EQ(merged.cameras[c].camera.params, rig.cameras[c].camera.params);
  }
  ExpectObjectAccurate(s, added->result, 2);
  std::printf("add-object: rms %.3f px, %d it, init %.3f s, solve %.3f s\n",
              added->result.summary.final_rms_px, added->result.summary.iterations,
              added->result.summary.init_seconds, added->result.summary.solve_seconds);

  auto tracker = MultiObjectTracker::Create(merged, TrackerOptions{});
  ASSERT_TRUE(tracker.ok()) << tracker.error().message;
  ASSERT_EQ(tracker->size(), 3);
  std::vector<TrackSummary> out;
  int tracked[3] = {0, 0, 0};
  double worst_mm[3] = {0, 0, 0};
  for (size_t f = 0; f < s.session.frames.size(); f += 5) {
    const FrameSet& fs = s.session.frames[f];
    tracker->Track(fs.cameras, fs.t_ns, &out);
    ASSERT_EQ(out.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      if (!out[k].has_pose) continue;
      ++tracked[k];
      const RigidObject& obj = merged.objects[k];
      const Rigid3d truth = s.rig_from_objects[k][f] *
                            s.truth.objects[k].Find(obj.reference_marker)->object_from_marker;
      worst_mm[k] = std::max(worst_mm[k],
                             1e3 * (truth.translation - out[k].rig_from_object.translation).norm());
    }
  }
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(merged.objects[k].id);
    EXPECT_GE(tracked[k], 28);  // of 30 frame sets
    EXPECT_LT(worst_mm[k], 3.0);
    std::printf("tracked %s in %d of 30 sets, worst %.3f mm\n", merged.objects[k].id.c_str(),
                tracked[k], worst_mm[k]);
  }
}

}  // namespace
}  // namespace mct
