// The per-frame IPPE flip check after the bundle adjustment (core/mapping/frame_check.h): on a
// synthetic rig whose state is the truth, frames are put on a wrong IPPE solution the way the BA
// leaves them (the contradicting detections marked as outliers) and must come back; frames that
// are right must not move; a frame seen through one marker only is resolved by its neighbours.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include <gtest/gtest.h>

#include "core/mapping/frame_check.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

using mapping::Detection;
using mapping::HypothesisSet;
using mapping::MapState;

constexpr double kRadToDeg = 180.0 / M_PI;

struct Fixture {
  synth::MappingSynth synth;
  HypothesisSet hyps;
  MapState state;
  std::vector<int64_t> t_ns;
};

// The truth as a mapper state (object frame = the synthetic body frame).
Fixture MakeFixture(int num_cameras, uint64_t seed) {
  synth::MappingSynthOptions o;
  o.num_cameras = num_cameras;
  o.radius = 1.3;
  o.num_frames = 60;
  o.seed = seed;
  Fixture f;
  f.synth = synth::MakeMappingSynth(o);
  std::map<std::string, int> skipped;
  auto hyps = mapping::BuildHypotheses(f.synth.session, 2.0, &skipped);
  EXPECT_TRUE(hyps.ok());
  f.hyps = *hyps;
  MapState& st = f.state;
  st.cameras = f.synth.session.cameras;
  for (const Camera& c : st.cameras) {
    const int i = f.synth.truth.CameraIndex(c.id);
    st.camera_from_rig.push_back(f.synth.truth.cameras.at(i).rig_from_camera.Inverse());
  }
  st.camera_mapped.assign(st.cameras.size(), true);
  for (const auto& m : f.synth.truth.objects.at(0).markers)
    st.object_from_marker[m.id] = m.object_from_marker;
  st.frame_posed.assign(f.synth.session.frames.size(), true);
  st.rig_from_object = f.synth.rig_from_object;
  st.detection_active.assign(f.hyps.detections.size(), true);
  for (const auto& fs : f.synth.session.frames) f.t_ns.push_back(fs.t_ns);
  return f;
}

// The pose of frame `frame` implied by the OTHER IPPE solution of detection k, and whether it
// differs from the truth by more than 30 deg (a real flip).
bool FlippedPose(const Fixture& f, int k, Rigid3d* pose) {
  const Detection& d = f.hyps.detections[k];
  if (d.num_hypotheses < 2) return false;
  const Rigid3d rig_from_camera = f.state.camera_from_rig[d.camera].Inverse();
  const Rigid3d marker_from_object = f.state.object_from_marker.at(d.marker).Inverse();
  for (int h = 0; h < 2; ++h) {
    const Rigid3d p = rig_from_camera * d.camera_from_marker[h] * marker_from_object;
    if (RotationAngleBetween(p, f.synth.rig_from_object[d.frame]) * kRadToDeg > 30.0) {
      *pose = p;
      return true;
    }
  }
  return false;
}

// Puts a frame seen by >= 2 cameras on the flipped solution of one of its detections and
// deactivates every other detection of it (what the BA's outlier pass does to a flipped frame).
int FlipOneMultiCameraFrame(Fixture* f) {
  for (size_t fr = 0; fr + 1 < f->hyps.frame_begin.size(); ++fr) {
    const int b = f->hyps.frame_begin[fr], e = f->hyps.frame_begin[fr + 1];
    std::set<int> cams;
    for (int k = b; k < e; ++k) cams.insert(f->hyps.detections[k].camera);
    if (cams.size() < 2) continue;
    for (int k = b; k < e; ++k) {
      Rigid3d pose;
      if (!FlippedPose(*f, k, &pose)) continue;
      f->state.rig_from_object[fr] = pose;
      for (int j = b; j < e; ++j) f->state.detection_active[j] = j == k;
      return static_cast<int>(fr);
    }
  }
  return -1;
}

// Picks a middle frame (20..39) with an ambiguous detection whose other IPPE solution gives
// the flipped object pose *pose, and unmaps every other detection of that frame (as if never
// seen), so that the frame rests on that one detection. False if there is none.
bool KeepOneAmbiguousDetection(Fixture* f, int* frame, int* keep, Rigid3d* pose) {
  *frame = -1;
  for (int fr = 20; fr < 40 && *frame < 0; ++fr)
    for (int k = f->hyps.frame_begin[fr]; k < f->hyps.frame_begin[fr + 1] && *frame < 0; ++k)
      if (FlippedPose(*f, k, pose)) *frame = fr, *keep = k;
  if (*frame < 0) return false;
  for (int k = f->hyps.frame_begin[*frame]; k < f->hyps.frame_begin[*frame + 1]; ++k)
    if (k != *keep) f->hyps.detections[k].marker = 999;
  return true;
}

TEST(MappingFlip, FlippedFrameWithOtherCamerasIsRestored) {
  Fixture f = MakeFixture(3, 11);
  const int flipped = FlipOneMultiCameraFrame(&f);
  ASSERT_GE(flipped, 0) << "no ambiguous detection in a multi-camera frame";
  const std::vector<Rigid3d> before = f.state.rig_from_object;
  mapping::FrameCheckOptions o;
  const auto sum = mapping::RecheckFramePoses(f.hyps, o, &f.t_ns, &f.state);
  ASSERT_EQ(sum.frames_changed, std::vector<int>{flipped});
  EXPECT_EQ(sum.frames_ambiguous, 0);
  EXPECT_LT(
      RotationAngleBetween(f.state.rig_from_object[flipped], f.synth.rig_from_object[flipped]) *
          kRadToDeg,
      0.5);
  EXPECT_LT(
      (f.state.rig_from_object[flipped].translation - f.synth.rig_from_object[flipped].translation)
          .norm(),
      1e-3);
  for (size_t fr = 0; fr < before.size(); ++fr)  // right frames do not move at all
    if (static_cast<int>(fr) != flipped) {
      EXPECT_EQ(f.state.rig_from_object[fr].translation, before[fr].translation) << fr;
    }
  // Its detections are active again, for the BA to judge.
  for (int k = f.hyps.frame_begin[flipped]; k < f.hyps.frame_begin[flipped + 1]; ++k)
    EXPECT_TRUE(f.state.detection_active[k]);
}

TEST(MappingFlip, SingleMarkerFrameIsResolvedByItsNeighbours) {
  Fixture f = MakeFixture(3, 11);
  // Keep one ambiguous detection of a middle frame: its own corners cannot tell the two IPPE
  // solutions apart, the neighbouring frames (33 ms away) can.
  int frame = -1, keep = -1;
  Rigid3d pose;
  ASSERT_TRUE(KeepOneAmbiguousDetection(&f, &frame, &keep, &pose));
  f.state.rig_from_object[frame] = pose;
  mapping::FrameCheckOptions o;

  MapState no_time = f.state;  // without frame times it cannot decide: pose kept, counted
  const auto kept = mapping::RecheckFramePoses(f.hyps, o, nullptr, &no_time);
  EXPECT_TRUE(kept.frames_changed.empty());
  EXPECT_EQ(kept.frames_unresolved, 1);

  const auto sum = mapping::RecheckFramePoses(f.hyps, o, &f.t_ns, &f.state);
  ASSERT_EQ(sum.frames_changed, std::vector<int>{frame});
  EXPECT_EQ(sum.frames_ambiguous, 1);
  EXPECT_LT(RotationAngleBetween(f.state.rig_from_object[frame], f.synth.rig_from_object[frame]) *
                kRadToDeg,
            5.0);  // one 12-17 px marker: a few degrees of noise, not a flip
}

// The 46.65 deg frame of the 3-camera paper replica at 1.3 m (cameras 0-2, seed 2, frame 127):
// one 15 px marker at 23 deg whose noisy corners fit the mirrored pose better (0.02 px RMS)
// by more than tau_e, so eq. 9 kept that single, wrong, solution. The check must still try the
// other IPPE solution and let the neighbours decide.
TEST(MappingFlip, DroppedSecondSolutionIsStillChecked) {
  Fixture f = MakeFixture(3, 11);
  int frame = -1, keep = -1;
  Rigid3d pose;
  ASSERT_TRUE(KeepOneAmbiguousDetection(&f, &frame, &keep, &pose));
  // Make the wrong solution the only hypothesis, the right one IPPE's dropped second solution.
  Detection& d = f.hyps.detections[keep];
  const Rigid3d rig_from_camera = f.state.camera_from_rig[d.camera].Inverse();
  const Rigid3d marker_from_object = f.state.object_from_marker.at(d.marker).Inverse();
  if (RotationAngleBetween(rig_from_camera * d.camera_from_marker[0] * marker_from_object, pose) >
      1e-9)
    std::swap(d.camera_from_marker[0], d.camera_from_marker[1]);
  d.num_hypotheses = 1;
  d.num_solutions = 2;
  f.state.rig_from_object[frame] = pose;
  const auto sum = mapping::RecheckFramePoses(f.hyps, {}, &f.t_ns, &f.state);
  ASSERT_EQ(sum.frames_changed, std::vector<int>{frame});
  EXPECT_LT(RotationAngleBetween(f.state.rig_from_object[frame], f.synth.rig_from_object[frame]) *
                kRadToDeg,
            5.0);
}

TEST(MappingFlip, CorrectStateIsLeftUntouched) {
  Fixture f = MakeFixture(5, 3);
  const MapState before = f.state;
  const auto sum = mapping::RecheckFramePoses(f.hyps, {}, &f.t_ns, &f.state);
  EXPECT_EQ(sum.frames_checked, static_cast<int>(before.rig_from_object.size()));
  EXPECT_TRUE(sum.frames_changed.empty());
  for (size_t fr = 0; fr < before.rig_from_object.size(); ++fr)
    EXPECT_EQ(f.state.rig_from_object[fr].translation, before.rig_from_object[fr].translation);
}

// End to end, the case seen on the 1.3 m replica with 3 cameras: one frame is seen through a
// single ambiguous marker whose better IPPE solution is the wrong one. Its overall RMS stays low
// (no retry fires); without the check the frame ends flipped, with it the neighbours decide.
TEST(MappingFlip, MapperResolvesSingleAmbiguousFrame) {
  Fixture f = MakeFixture(3, 11);
  DetectionSession session = f.synth.session;
  int frame = -1;
  for (int fr = 20; fr < 40 && frame < 0; ++fr)
    for (int k = f.hyps.frame_begin[fr]; k < f.hyps.frame_begin[fr + 1] && frame < 0; ++k) {
      const Detection& d = f.hyps.detections[k];
      if (d.num_hypotheses < 2) continue;
      const Rigid3d truth = f.state.camera_from_rig[d.camera] * f.synth.rig_from_object[fr] *
                            f.state.object_from_marker.at(d.marker);
      if (RotationAngleBetween(d.camera_from_marker[0], truth) * kRadToDeg < 30.0) continue;
      frame = fr;  // keep only this detection in this frame
      for (size_t c = 0; c < session.frames[fr].cameras.size(); ++c) {
        auto& list = session.frames[fr].cameras[c];
        if (static_cast<int>(c) != d.camera) list.clear();
        std::erase_if(list, [&](const MarkerObservation& m) { return m.id != d.marker; });
      }
    }
  ASSERT_GE(frame, 0) << "no detection whose better IPPE solution is flipped";
  MapperOptions off;
  off.recheck_frames = false;
  auto without = RunMapper(session, off);
  auto with = RunMapper(session, {});
  ASSERT_TRUE(without.ok() && with.ok());
  const auto e_without = synth::CompareWithTruth(f.synth, *without);
  const auto e_with = synth::CompareWithTruth(f.synth, *with);
  std::printf("frame %d: max rotation error %.2f deg without the check, %.2f deg with it\n", frame,
              e_without.pose_max_deg, e_with.pose_max_deg);
  EXPECT_GT(e_without.pose_max_deg, 30.0);  // the failure this check exists for
  EXPECT_LT(e_with.pose_max_deg, 2.0);
  EXPECT_EQ(with->summary.frames_posed, without->summary.frames_posed);
  EXPECT_LT(with->summary.final_rms_px, 0.4);
  EXPECT_EQ(with->summary.skipped.count(
                "frame: re-solved from another IPPE solution after the bundle adjustment"),
            1u);
}

TEST(MappingFlip, OptionsCheck) {
  mapping::FrameCheckOptions o;
  EXPECT_TRUE(o.Check(nullptr));
  o.max_cost_ratio = 1.0;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_FALSE(why.empty());
}

}  // namespace
}  // namespace mct
