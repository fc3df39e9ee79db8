// ObjectTracker robustness: outlier markers, NaN / degenerate input, state machine, several
// objects, determinism.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "core/tracking/multi_tracker.h"
#include "core/tracking/tracker.h"
#include "tests/support/tracking_synth.h"

namespace mct {
namespace {

using synth::PerCamera;

constexpr int64_t kFrameNs = 33'333'333;
constexpr double kDeg = M_PI / 180.0;

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return RotationAngleBetween(a, b) / kDeg; }
double TransErrMm(const Rigid3d& a, const Rigid3d& b) {
  return 1e3 * (a.translation - b.translation).norm();
}

// Shifts every corner of marker `id` in camera `camera` by (dx, dy).
bool Shift(PerCamera* dets, int camera, int id, double dx, double dy) {
  for (auto& obs : (*dets)[camera])
    if (obs.id == id) {
      for (auto& uv : obs.corners) uv += Eigen::Vector2d(dx, dy);
      return true;
    }
  return false;
}

TEST(TrackingRobust, OutlierMarkerIsRejectedAndPoseStaysAccurate) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(31);
  for (bool cold : {false, true}) {
    ObjectTracker tracker(rig.calibration, 0, {});
    const Rigid3d t0 = synth::TruthPose(rig, 0, 0.0);
    if (!cold) {
      ASSERT_TRUE(tracker.Track(synth::Render(rig, {t0}, 0.2, &rng), 0).has_pose);
    }
    const Rigid3d truth = synth::TruthPose(rig, 0, kFrameNs * 1e-9);
    PerCamera dets = synth::Render(rig, {truth}, 0.2, &rng);
    int cam = 0;
    while (dets[cam].size() < 2) ++cam;
    const int bad_id = dets[cam][0].id;
    ASSERT_TRUE(Shift(&dets, cam, bad_id, 10.0, 0.0));
    const TrackSummary s = tracker.Track(dets, kFrameNs);
    ASSERT_TRUE(s.has_pose) << TrackFailureName(s.failure);
    EXPECT_EQ(s.cold_start, cold);
    EXPECT_EQ(s.outliers_rejected, 1);
    EXPECT_EQ(s.detections, synth::CountDetections(dets) - 1);
    // The used cameras / markers are those of every detection but the rejected one (also after
    // a cold start, whose later candidates' solves must not leave their flags behind).
    std::vector<int> want_cams, want_ids, cams, ids;
    for (int c = 0; c < static_cast<int>(dets.size()); ++c)
      for (const auto& o : dets[c]) {
        if (c == cam && o.id == bad_id) continue;
        want_cams.push_back(c);
        want_ids.push_back(o.id);
      }
    for (auto* v : {&want_cams, &want_ids}) {
      std::sort(v->begin(), v->end());
      v->erase(std::unique(v->begin(), v->end()), v->end());
    }
    tracker.UsedObservations(&cams, &ids);
    EXPECT_EQ(cams, want_cams);
    EXPECT_EQ(ids, want_ids);
    EXPECT_EQ(static_cast<int>(ids.size()), s.markers);
    EXPECT_EQ(static_cast<int>(cams.size()), s.cameras);
    EXPECT_LT(s.rms_px, 0.5);
    EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 0.2);
    EXPECT_LT(TransErrMm(s.rig_from_object, truth), 0.8);
    EXPECT_FALSE(tracker.Track(PerCamera(dets.size()), 2 * kFrameNs).has_pose);
    tracker.UsedObservations(&cams, &ids);
    EXPECT_TRUE(cams.empty() && ids.empty());
  }
}

TEST(TrackingRobust, WithoutRejectionTheOutlierWouldBiasThePose) {
  // Guards the test above: the shifted marker is a real disturbance for a plain least squares.
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(31);
  TrackerOptions plain;
  plain.loss = RobustLoss::kNone;
  plain.max_outlier_rounds = 0;
  plain.max_rms_px = 100.0;
  const Rigid3d truth = synth::TruthPose(rig, 0, 0.0);
  PerCamera dets = synth::Render(rig, {truth}, 0.0, &rng);
  int cam = 0;
  while (dets[cam].size() < 2) ++cam;
  ASSERT_TRUE(Shift(&dets, cam, dets[cam][0].id, 10.0, 0.0));
  ObjectTracker biased(rig.calibration, 0, plain), robust(rig.calibration, 0, {});
  const TrackSummary b = biased.Track(dets, 0), r = robust.Track(dets, 0);
  ASSERT_TRUE(b.has_pose && r.has_pose);
  EXPECT_GT(TransErrMm(b.rig_from_object, truth), 5.0 * TransErrMm(r.rig_from_object, truth));
}

TEST(TrackingRobust, NanCornersNeverGiveAPose) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(41);
  const Rigid3d truth = synth::TruthPose(rig, 0, 0.2);
  const PerCamera clean = synth::Render(rig, {truth}, 0.2, &rng);
  ObjectTracker tracker(rig.calibration, 0, {});
  ASSERT_TRUE(tracker.Track(clean, 0).has_pose);
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    PerCamera all_bad = clean;
    for (auto& cam : all_bad)
      for (auto& obs : cam) obs.corners[2].x() = bad;
    const TrackSummary s = tracker.Track(all_bad, kFrameNs);
    EXPECT_FALSE(s.has_pose);
    EXPECT_EQ(s.failure, TrackFailure::kNoDetections);
    EXPECT_EQ(s.invalid_detections, synth::CountDetections(clean));
    EXPECT_TRUE(s.rig_from_object.translation.allFinite());
  }
  // One bad detection among good ones: ignored, the pose comes from the rest.
  PerCamera one_bad = clean;
  int cam = 0;
  while (one_bad[cam].empty()) ++cam;
  one_bad[cam][0].corners[0].y() = std::nan("");
  const TrackSummary s = tracker.Track(one_bad, 2 * kFrameNs);
  ASSERT_TRUE(s.has_pose);
  EXPECT_EQ(s.invalid_detections, 1);
  EXPECT_TRUE(s.rig_from_object.translation.allFinite());
  EXPECT_TRUE(s.covariance.allFinite());
  EXPECT_LT(TransErrMm(s.rig_from_object, truth), 1.0);
}

TEST(TrackingRobust, DegenerateOrAbsurdCornersGiveNoPose) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(43);
  const PerCamera clean = synth::Render(rig, {synth::TruthPose(rig, 0, 0.4)}, 0.2, &rng);
  int cam = 0;
  while (clean[cam].empty()) ++cam;
  const PerCamera single = synth::Keep(clean, cam, clean[cam][0].id);
  // All four corners at one pixel: IPPE fails, and no pose may come out of the solver either.
  PerCamera collapsed = single;
  for (auto& uv : collapsed[cam][0].corners) uv = Eigen::Vector2d(300.0, 200.0);
  // Collinear corners.
  PerCamera line = single;
  for (int l = 0; l < 4; ++l) line[cam][0].corners[l] = Eigen::Vector2d(100.0 + 10.0 * l, 200.0);
  // Corners far outside any image.
  PerCamera absurd = single;
  for (auto& uv : absurd[cam][0].corners) uv *= 1e12;
  for (const PerCamera* dets : {&collapsed, &line, &absurd}) {
    ObjectTracker fresh(rig.calibration, 0, {});
    const TrackSummary s = fresh.Track(*dets, 0);
    EXPECT_FALSE(s.has_pose) << TrackFailureName(s.failure);
    EXPECT_NE(s.failure, TrackFailure::kNone);
    EXPECT_EQ(s.state, TrackState::kSearching);
    // Warm: a tracker with a prior must not accept them either.
    ObjectTracker warm(rig.calibration, 0, {});
    ASSERT_TRUE(warm.Track(clean, 0).has_pose);
    EXPECT_FALSE(warm.Track(*dets, kFrameNs).has_pose);
  }
}

TEST(TrackingRobust, StateMachineTrackingLostReacquire) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  TrackerOptions options;
  options.lost_after_frames = 3;
  ObjectTracker tracker(rig.calibration, 0, options);
  std::mt19937_64 rng(51);
  const PerCamera none(5);
  int64_t t = 0;
  // Searching while nothing is seen.
  EXPECT_EQ(tracker.Track(none, t).state, TrackState::kSearching);
  auto frame = [&](int f) {
    return synth::Render(rig, {synth::TruthPose(rig, 0, f / 30.0)}, 0.2, &rng);
  };
  TrackSummary s = tracker.Track(frame(1), t += kFrameNs);
  EXPECT_TRUE(s.has_pose && s.cold_start);
  EXPECT_EQ(s.state, TrackState::kTracking);
  s = tracker.Track(frame(2), t += kFrameNs);
  EXPECT_TRUE(s.has_pose && !s.cold_start);
  // Misses 1 and 2 coast in kTracking; miss 3 loses the object.
  for (int miss = 1; miss <= 3; ++miss) {
    s = tracker.Track(none, t += kFrameNs);
    EXPECT_FALSE(s.has_pose);
    EXPECT_EQ(s.failure, TrackFailure::kNoDetections);
    EXPECT_EQ(s.state, miss < 3 ? TrackState::kTracking : TrackState::kLost) << miss;
  }
  s = tracker.Track(none, t += kFrameNs);
  EXPECT_EQ(s.state, TrackState::kLost);
  // Re-acquired by a cold start far from the old pose.
  const Rigid3d truth = synth::TruthPose(rig, 0, 4.0);
  s = tracker.Track(synth::Render(rig, {truth}, 0.2, &rng), t += kFrameNs);
  ASSERT_TRUE(s.has_pose);
  EXPECT_TRUE(s.cold_start);
  EXPECT_EQ(s.state, TrackState::kTracking);
  EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 0.3);
  // A coasting miss followed by detections: warm start again.
  s = tracker.Track(none, t += kFrameNs);
  EXPECT_EQ(s.state, TrackState::kTracking);
  s = tracker.Track(synth::Render(rig, {synth::TruthPose(rig, 0, 4.0 + 2 / 30.0)}, 0.2, &rng),
                    t += kFrameNs);
  EXPECT_TRUE(s.has_pose && !s.cold_start);
  tracker.Reset();
  EXPECT_EQ(tracker.state(), TrackState::kSearching);
  EXPECT_FALSE(tracker.Predict(t));
}

TEST(TrackingRobust, WrongWarmStartFallsBackToColdStart) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(61);
  ObjectTracker tracker(rig.calibration, 0, {});
  ASSERT_TRUE(
      tracker.Track(synth::Render(rig, {synth::TruthPose(rig, 0, 0.0)}, 0.2, &rng), 0).has_pose);
  // The object jumps by half a turn between two frame sets (e.g. a dropped stream).
  const Rigid3d truth = synth::TruthPose(rig, 0, 3.5);
  const TrackSummary s = tracker.Track(synth::Render(rig, {truth}, 0.2, &rng), kFrameNs);
  ASSERT_TRUE(s.has_pose);
  EXPECT_TRUE(s.cold_start);
  EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 0.3);
}

TEST(TrackingRobust, SeveralObjectsWithDisjointMarkers) {
  synth::TrackingSynthOptions o;
  o.num_objects = 3;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  auto multi = MultiObjectTracker::Create(rig.calibration, {});
  ASSERT_TRUE(multi.ok()) << multi.error().message;
  ASSERT_EQ(multi->size(), 3);
  std::mt19937_64 rng(71);
  std::vector<TrackSummary> out;
  for (int f = 0; f < 20; ++f) {
    std::vector<Rigid3d> truth;
    for (int k = 0; k < 3; ++k) truth.push_back(synth::TruthPose(rig, k, f / 30.0));
    multi->Track(synth::Render(rig, truth, 0.2, &rng), f * kFrameNs, &out);
    ASSERT_EQ(out.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(out[k].has_pose) << "object " << k << " frame " << f;
      EXPECT_LT(RotErrDeg(out[k].rig_from_object, truth[k]), 0.4);
      EXPECT_LT(TransErrMm(out[k].rig_from_object, truth[k]), 1.5);
    }
  }
  // Only object 1 visible: the others miss, object 1 keeps its pose.
  PerCamera only1 = synth::Render(rig, {synth::TruthPose(rig, 1, 21 / 30.0)}, 0.2, &rng);
  for (auto& cam : only1)
    for (auto& obs : cam) obs.id += 10;  // rendered as object 0's layout, relabelled as object 1
  multi->Track(only1, 21 * kFrameNs, &out);
  EXPECT_FALSE(out[0].has_pose);
  EXPECT_FALSE(out[2].has_pose);
  // Shared ids are rejected at creation.
  Calibration shared = rig.calibration;
  shared.objects[2].markers[0].id = shared.objects[0].markers[3].id;
  EXPECT_FALSE(MultiObjectTracker::Create(shared, {}).ok());
}

TEST(TrackingRobust, DeterministicAcrossRuns) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  auto run = [&] {
    std::mt19937_64 rng(81);
    ObjectTracker tracker(rig.calibration, 0, {});
    std::vector<TrackSummary> out;
    for (int f = 0; f < 20; ++f)
      out.push_back(tracker.Track(
          synth::Render(rig, {synth::TruthPose(rig, 0, f / 30.0)}, 0.3, &rng), f * kFrameNs));
    return out;
  };
  const auto a = run(), b = run();
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_TRUE(a[i].has_pose);
    EXPECT_EQ(a[i].rig_from_object.rotation.coeffs(), b[i].rig_from_object.rotation.coeffs());
    EXPECT_EQ(a[i].rig_from_object.translation, b[i].rig_from_object.translation);
    EXPECT_EQ(a[i].covariance, b[i].covariance);
    EXPECT_EQ(a[i].iterations, b[i].iterations);
  }
}

// One camera sees two coplanar markers (the others stopped): the flipped pose projects almost
// the same, and a warm start followed the wrong branch (45-52 deg, 43-50 mm off, published
// with a 3-5 deg sigma). The scene loops every 60 frames like bench/scaleout_netns.sh's replay.
struct SingleCameraRun {
  int sets = 0, poses = 0, ambiguous = 0, wrong = 0, dishonest = 0;
  // Ambiguous sets posed on the prediction, the longest run of them, and wrong poses (> 10 deg)
  // from the second set of a run on (extrapolated from bridged poses, not from the anchor).
  int bridged = 0, longest_bridge = 0, wrong_in_run = 0;
  double worst_deg = 0.0;
};

SingleCameraRun TrackOneCamera(const synth::TrackingRig& rig, int cam,
                               const TrackerOptions& options) {
  std::mt19937_64 rng(91 + cam);
  ObjectTracker tracker(rig.calibration, 0, options);
  SingleCameraRun run;
  int bridge = 0;
  for (int f = 0; f < 300; ++f) {
    const Rigid3d truth = synth::TruthPose(rig, 0, (f % 60) / 30.0);
    PerCamera dets = synth::Render(rig, {truth}, 0.3, &rng);
    if (f >= 10) dets = synth::Keep(dets, cam);  // all cameras first: a good prediction
    const TrackSummary s = tracker.Track(dets, f * kFrameNs);
    if (f < 10) continue;
    ++run.sets;
    run.ambiguous += s.failure == TrackFailure::kAmbiguous;
    const bool bridged = s.has_pose && s.ambiguity_ratio < options.min_ambiguity_ratio;
    bridge = bridged ? bridge + 1 : 0;
    run.bridged += bridged;
    run.longest_bridge = std::max(run.longest_bridge, bridge);
    if (!s.has_pose) continue;
    ++run.poses;
    const double deg = RotErrDeg(s.rig_from_object, truth);
    run.worst_deg = std::max(run.worst_deg, deg);
    run.wrong += deg > 10.0;
    run.wrong_in_run += bridge >= 2 && deg > 10.0;
    // Error against the published covariance: chi2(6) exceeds 100 with p ~ 1e-19.
    const Vector6d e = PerturbationBetween(s.rig_from_object, truth);
    run.dishonest += e.dot(s.covariance.ldlt().solve(e)) > 100.0;
  }
  return run;
}

TEST(TrackingRobust, AmbiguousSingleCameraPoseIsNotPublished) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  TrackerOptions off;
  off.min_ambiguity_ratio = 1.0;  // the gate off: today's code before the gate
  // ... and without the velocity restart (off by default too), which stops a flip's jump from
  // being extrapolated into the next set (fewer wrong poses without the gate: the guard below is
  // about the gate).
  off.velocity_restart_factor = 0.0;
  const SingleCameraRun before = TrackOneCamera(rig, 1, off);
  const SingleCameraRun after = TrackOneCamera(rig, 1, {});
  // Guard: without the gate this scene publishes wrong poses as good ones.
  EXPECT_GE(before.wrong, 8);
  EXPECT_GT(before.worst_deg, 40.0);
  EXPECT_GE(before.dishonest, 8);
  EXPECT_EQ(before.ambiguous, 0);
  EXPECT_EQ(after.wrong, 0) << after.worst_deg;
  EXPECT_EQ(after.dishonest, 0);
  // Here the flipped minimum explains the corners better (ratio >= 2): it is reported instead.
  // Unambiguous single views are still tracked.
  EXPECT_GE(after.poses, 0.7 * after.sets);
  EXPECT_EQ(after.poses + after.ambiguous, after.sets);
  // Every camera: far fewer poses off their covariance (a few remain: a single minimum pulled
  // off by the noise, not a flip; docs/benchmarks.md).
  int dishonest_before = 0, dishonest_after = 0, poses_after = 0, ambiguous = 0;
  int bridged = 0, longest_bridge = 0, wrong_in_run = 0;
  for (int cam = 0; cam < 5; ++cam) {
    const SingleCameraRun b = TrackOneCamera(rig, cam, off), r = TrackOneCamera(rig, cam, {});
    dishonest_before += b.dishonest;
    dishonest_after += r.dishonest;
    poses_after += r.poses;
    ambiguous += r.ambiguous;
    bridged += r.bridged;
    longest_bridge = std::max(longest_bridge, r.longest_bridge);
    wrong_in_run += r.wrong_in_run;
  }
  EXPECT_GT(ambiguous, 0);
  EXPECT_LT(4 * dishonest_after, dishonest_before);
  EXPECT_LT(dishonest_after, 0.01 * poses_after);
  EXPECT_GT(bridged, 0);
  EXPECT_GE(longest_bridge, 3);  // runs of ambiguous sets are bridged, not only single sets
  EXPECT_EQ(wrong_in_run, 0);    // and a run does not drift onto the other branch
  // Bridging off: the runs' sets are refused instead.
  TrackerOptions no_bridge;
  no_bridge.max_ambiguous_bridge_ns = 0;
  int ambiguous_no_bridge = 0;
  for (int cam = 0; cam < 5; ++cam) {
    const SingleCameraRun r = TrackOneCamera(rig, cam, no_bridge);
    EXPECT_EQ(r.bridged, 0);
    ambiguous_no_bridge += r.ambiguous;
  }
  EXPECT_GT(ambiguous_no_bridge, ambiguous);
  TrackerOptions below_one;
  below_one.min_ambiguity_ratio = 0.5;
  EXPECT_FALSE(below_one.Check());
}

}  // namespace
}  // namespace mct
