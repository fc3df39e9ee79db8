// ObjectTracker on synthetic 5-camera data: warm and cold starts, single camera / marker, analytic
// Jacobian vs central differences, covariance vs the spread of repeated noisy solves.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "core/markers/ippe.h"
#include "core/tracking/pose_solver.h"
#include "core/tracking/tracker.h"
#include "tests/support/tracking_synth.h"

namespace mct {
namespace {

using synth::PerCamera;

constexpr int64_t kFrameNs = 33'333'333;  // 30 Hz
constexpr double kDeg = M_PI / 180.0;

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return RotationAngleBetween(a, b) / kDeg; }
double TransErrMm(const Rigid3d& a, const Rigid3d& b) {
  return 1e3 * (a.translation - b.translation).norm();
}

TEST(Tracking, OptionsCheckRejectsBadValues) {
  TrackerOptions o;
  EXPECT_TRUE(o.Check());
  std::string why;
  o.loss_px = -1.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_FALSE(why.empty());
  o = TrackerOptions();
  o.tau_e = 0.5;
  EXPECT_FALSE(o.Check());
  o = TrackerOptions();
  o.lost_after_frames = 0;
  EXPECT_FALSE(o.Check());
  o = TrackerOptions();
  o.outlier_px = std::nan("");
  EXPECT_FALSE(o.Check());
}

TEST(Tracking, ValidateRejectsBadCalibration) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  EXPECT_TRUE(ObjectTracker::Validate(rig.calibration, 0, {}).ok());
  EXPECT_FALSE(ObjectTracker::Validate(rig.calibration, 1, {}).ok());
  Calibration bad = rig.calibration;
  bad.objects[0].markers[3].size = 0.0;
  EXPECT_FALSE(ObjectTracker::Validate(bad, 0, {}).ok());
}

TEST(Tracking, ColdStartThenWarmStartsFollowTrajectory) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  ObjectTracker tracker(rig.calibration, 0, {});
  EXPECT_EQ(tracker.state(), TrackState::kSearching);
  std::mt19937_64 rng(11);
  double max_rot = 0.0, max_mm = 0.0;
  for (int f = 0; f < 60; ++f) {
    const Rigid3d truth = synth::TruthPose(rig, 0, f * kFrameNs * 1e-9);
    const PerCamera dets = synth::Render(rig, {truth}, 0.2, &rng);
    const TrackSummary s = tracker.Track(dets, f * kFrameNs);
    ASSERT_TRUE(s.has_pose) << "frame " << f << " " << TrackFailureName(s.failure);
    EXPECT_EQ(s.cold_start, f == 0);
    EXPECT_EQ(s.state, TrackState::kTracking);
    EXPECT_EQ(s.detections, synth::CountDetections(dets));
    EXPECT_EQ(s.corners, 4 * s.detections);
    EXPECT_EQ(s.outliers_rejected, 0);
    EXPECT_GE(s.cameras, 3);
    EXPECT_LT(s.rms_px, 0.5);
    if (f > 0) {
      EXPECT_LE(s.iterations, 6);
    }
    max_rot = std::max(max_rot, RotErrDeg(s.rig_from_object, truth));
    max_mm = std::max(max_mm, TransErrMm(s.rig_from_object, truth));
  }
  EXPECT_LT(max_rot, 0.3);
  EXPECT_LT(max_mm, 1.0);
}

TEST(Tracking, ConstantVelocityPredictionBeatsLastPose) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  ObjectTracker tracker(rig.calibration, 0, {});
  std::mt19937_64 rng(3);
  for (int f = 0; f < 3; ++f) {
    const Rigid3d truth = synth::TruthPose(rig, 0, f * kFrameNs * 1e-9);
    ASSERT_TRUE(tracker.Track(synth::Render(rig, {truth}, 0.0, &rng), f * kFrameNs).has_pose);
  }
  const Rigid3d last = synth::TruthPose(rig, 0, 2 * kFrameNs * 1e-9);
  const Rigid3d next = synth::TruthPose(rig, 0, 3 * kFrameNs * 1e-9);
  const std::optional<Rigid3d> pred = tracker.Predict(3 * kFrameNs);
  ASSERT_TRUE(pred);
  EXPECT_LT(RotErrDeg(*pred, next), 0.2 * RotErrDeg(last, next));
  EXPECT_LT(TransErrMm(*pred, next), 0.2 * TransErrMm(last, next));
}

// The object jumps (20 deg, 20 mm within one period: re-acquired elsewhere, or a looped
// recording's wrap) and then moves on smoothly from there. The pose after the jump is tracked;
// the prediction for the frame after it must not extrapolate the jump a second time (the
// detection threads would search every marker where it is not, docs/benchmarks.md scale-out).
TEST(Tracking, JumpRestartsTheVelocity) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  TrackerOptions on;
  on.velocity_restart_factor = 2.0;  // off by default (tracker_options.h)
  ObjectTracker tracker(rig.calibration, 0, on);
  std::mt19937_64 rng(5);
  const Rigid3d jump(Eigen::Quaterniond(Eigen::AngleAxisd(20.0 * kDeg, Eigen::Vector3d::UnitY())),
                     Eigen::Vector3d(0.02, 0.0, 0.0));
  constexpr int kJump = 6;
  auto truth = [&](int f) {
    const Rigid3d p = synth::TruthPose(rig, 0, f * kFrameNs * 1e-9);
    if (f < kJump) return p;
    return Rigid3d(p.rotation * jump.rotation, p.translation + jump.translation);
  };
  for (int f = 0; f < 12; ++f) {
    const TrackSummary s = tracker.Track(synth::Render(rig, {truth(f)}, 0.1, &rng), f * kFrameNs);
    ASSERT_TRUE(s.has_pose) << "frame " << f;
    EXPECT_LT(RotErrDeg(s.rig_from_object, truth(f)), 0.3) << "frame " << f;
    EXPECT_EQ(s.velocity_restarted, f == kJump) << "frame " << f;  // smooth motion keeps it
    if (f != kJump) continue;
    const std::optional<Rigid3d> pred = tracker.Predict((f + 1) * kFrameNs);
    ASSERT_TRUE(pred);
    // One period's motion at most (the pose after the jump, not the jump once more: 20 deg).
    const double step_deg = RotErrDeg(truth(f), truth(f + 1));
    EXPECT_LT(RotErrDeg(*pred, truth(f + 1)), step_deg + 0.5);
    EXPECT_LT(TransErrMm(*pred, truth(f + 1)), TransErrMm(truth(f), truth(f + 1)) + 1.0);
  }
  // Two frames after the jump the constant velocity is back (the prediction beats the last pose).
  const std::optional<Rigid3d> pred = tracker.Predict(12 * kFrameNs);
  ASSERT_TRUE(pred);
  EXPECT_LT(RotErrDeg(*pred, truth(12)), 0.5 * RotErrDeg(truth(11), truth(12)));

  // What the restart prevents (velocity_restart_factor 0, the default): the jump extrapolated.
  TrackerOptions off;
  off.velocity_restart_factor = 0.0;
  ObjectTracker old(rig.calibration, 0, off);
  for (int f = 0; f <= kJump; ++f) {
    const TrackSummary s = old.Track(synth::Render(rig, {truth(f)}, 0.1, &rng), f * kFrameNs);
    ASSERT_TRUE(s.has_pose) << "frame " << f;
    EXPECT_FALSE(s.velocity_restarted);
  }
  const std::optional<Rigid3d> extrapolated = old.Predict((kJump + 1) * kFrameNs);
  ASSERT_TRUE(extrapolated);
  EXPECT_GT(RotErrDeg(*extrapolated, truth(kJump + 1)), 10.0);
}

// Fresh trackers at many poses: the cold start (max-ratio detection, candidates scored on all
// corners) must never keep a flipped IPPE solution.
TEST(Tracking, ColdStartFromMaxRatioIsCorrectAtManyPoses) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(5);
  int ambiguous_top = 0;
  for (int i = 0; i < 40; ++i) {
    const Rigid3d truth = synth::TruthPose(rig, 0, 0.37 * i);
    const PerCamera dets = synth::Render(rig, {truth}, 0.3, &rng);
    ObjectTracker tracker(rig.calibration, 0, {});
    const TrackSummary s = tracker.Track(dets, 0);
    ASSERT_TRUE(s.has_pose) << i;
    EXPECT_TRUE(s.cold_start);
    EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 0.5) << i;
    EXPECT_LT(TransErrMm(s.rig_from_object, truth), 1.5) << i;
    // How often a single-detection estimate would have been wrong (informative).
    for (size_t c = 0; c < dets.size(); ++c)
      for (const auto& obs : dets[c]) {
        auto h = SolveMarkerPose(rig.calibration.cameras[c].camera, obs.corners, 0.04);
        if (h && h->ambiguity_ratio < 2.0) ++ambiguous_top;
      }
  }
  RecordProperty("ambiguous_detections", ambiguous_top);
}

// The daemon solves IPPE on its detection threads: given hypotheses are used as they are (no
// IPPE on the tracker) and give the same pose; missing entries are solved by the tracker.
TEST(Tracking, ColdStartUsesGivenHypotheses) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(9);
  const Rigid3d truth = synth::TruthPose(rig, 0, 1.1);
  const PerCamera dets = synth::Render(rig, {truth}, 0.3, &rng);
  const int n = synth::CountDetections(dets);
  ASSERT_GT(n, 3);
  std::vector<std::vector<std::optional<MarkerPoseHypotheses>>> hyps(dets.size());
  for (size_t c = 0; c < dets.size(); ++c)
    for (const auto& obs : dets[c])
      hyps[c].push_back(
          SolveMarkerPose(rig.calibration.cameras[c].camera, obs.corners, rig.options.marker_size));
  ObjectTracker own(rig.calibration, 0, {}), given(rig.calibration, 0, {});
  const TrackSummary a = own.Track(dets, 0);
  const TrackSummary b = given.Track(dets, hyps, 0);
  ASSERT_TRUE(a.has_pose && b.has_pose);
  EXPECT_TRUE(a.cold_start && b.cold_start);
  EXPECT_EQ(a.ippe_solved, n);
  EXPECT_EQ(b.ippe_solved, 0);
  EXPECT_LT(RotErrDeg(a.rig_from_object, b.rig_from_object), 1e-9);
  EXPECT_LT(TransErrMm(a.rig_from_object, b.rig_from_object), 1e-9);
  // Wrong hypotheses (another object pose) are taken as given: the start differs.
  std::vector<std::vector<std::optional<MarkerPoseHypotheses>>> wrong = hyps;
  int missing = 0;
  for (auto& v : wrong)
    for (auto& h : v)
      if (h) {
        for (auto& p : h->camera_from_marker) p.translation *= 3.0;  // 3x too far
      } else {
        ++missing;
      }
  ObjectTracker misled(rig.calibration, 0, {});
  const TrackSummary w = misled.Track(dets, wrong, 0);
  EXPECT_EQ(w.ippe_solved, missing);
  EXPECT_GT(w.iterations, b.iterations);
  // Short vectors: the rest is solved here.
  hyps.resize(1);
  ObjectTracker partial(rig.calibration, 0, {});
  const TrackSummary p = partial.Track(dets, hyps, 0);
  EXPECT_EQ(p.ippe_solved, n - static_cast<int>(dets[0].size()));
  EXPECT_TRUE(p.has_pose);
}

TEST(Tracking, SingleCameraKeepsTracking) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  ObjectTracker tracker(rig.calibration, 0, {});
  std::mt19937_64 rng(17);
  int frames = 0;
  for (int f = 0; f < 30; ++f) {
    const Rigid3d truth = synth::TruthPose(rig, 0, f * kFrameNs * 1e-9);
    const PerCamera all = synth::Render(rig, {truth}, 0.2, &rng);
    // First frame with all cameras, then camera 2 alone.
    const PerCamera dets = f == 0 ? all : synth::Keep(all, 2);
    if (synth::CountDetections(dets) < 2) continue;
    const TrackSummary s = tracker.Track(dets, f * kFrameNs);
    ASSERT_TRUE(s.has_pose) << f;
    if (f == 0) continue;
    ++frames;
    EXPECT_EQ(s.cameras, 1);
    EXPECT_FALSE(s.cold_start);
    // Weak geometry (one camera, few 4 cm markers): judge the error against the reported
    // covariance (Mahalanobis, chi2(6) 99.9% = 22.5) plus loose absolute bounds.
    const Vector6d e = PerturbationBetween(truth, s.rig_from_object);
    EXPECT_LT(e.dot(s.covariance.inverse() * e), 22.5) << f;
    EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 5.0) << f << " markers " << s.markers;
    EXPECT_LT(TransErrMm(s.rig_from_object, truth), 15.0) << f;  // depth is the weak direction
  }
  EXPECT_GE(frames, 10);
}

TEST(Tracking, SingleMarkerInSingleCameraGivesPose) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::mt19937_64 rng(23);
  int tested = 0, cold_posed = 0;
  for (int i = 0; i < 10; ++i) {
    const Rigid3d truth = synth::TruthPose(rig, 0, 0.5 * i);
    const PerCamera all = synth::Render(rig, {truth}, 0.1, &rng);
    int cam = 0;
    while (cam < 5 && all[cam].empty()) ++cam;
    ASSERT_LT(cam, 5);
    const PerCamera one = synth::Keep(all, cam, all[cam][0].id);
    // Warm: tracker primed with the full set, then a single marker.
    ObjectTracker tracker(rig.calibration, 0, {});
    ASSERT_TRUE(tracker.Track(all, 0).has_pose);
    const TrackSummary s = tracker.Track(one, kFrameNs);
    ASSERT_TRUE(s.has_pose) << i;
    EXPECT_EQ(s.markers, 1);
    EXPECT_EQ(s.cameras, 1);
    EXPECT_EQ(s.corners, 4);
    EXPECT_LT(RotErrDeg(s.rig_from_object, truth), 3.0) << i;
    EXPECT_LT(TransErrMm(s.rig_from_object, truth), 15.0) << i;
    // Cold: a fresh tracker returns a pose that reprojects the four corners, unless the
    // marker's flipped pose explains them about as well (nothing to choose by: no pose). A pose
    // it does return must be the true minimum, not the flip (the flip is tens of degrees off).
    ObjectTracker fresh(rig.calibration, 0, {});
    const TrackSummary c = fresh.Track(one, 0);
    if (c.has_pose) {
      ++cold_posed;
      EXPECT_TRUE(c.cold_start);
      EXPECT_LT(c.rms_px, 0.5);
      EXPECT_GE(c.ambiguity_ratio, TrackerOptions{}.min_ambiguity_ratio);
      EXPECT_LT(RotErrDeg(c.rig_from_object, truth), 3.0) << i;
      EXPECT_LT(TransErrMm(c.rig_from_object, truth), 15.0) << i;
    } else {
      EXPECT_EQ(c.failure, TrackFailure::kAmbiguous) << TrackFailureName(c.failure);
      EXPECT_LT(c.ambiguity_ratio, TrackerOptions{}.min_ambiguity_ratio);
      EXPECT_EQ(c.state, TrackState::kSearching);
    }
    ++tested;
  }
  EXPECT_EQ(tested, 10);
  std::printf("cold single-marker poses: %d of %d (the rest refused as ambiguous)\n", cold_posed,
              tested);
}

TEST(Tracking, AnalyticJacobianMatchesCentralDifferences) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::vector<TrackerCamera> cams;
  for (const auto& c : rig.calibration.cameras) {
    const Rigid3d cfr = c.rig_from_camera.Inverse();
    cams.push_back({c.camera, cfr.rotation.toRotationMatrix(), cfr.translation});
  }
  const Rigid3d pose = synth::TruthPose(rig, 0, 1.3);
  std::mt19937_64 rng(2);
  const PerCamera dets = synth::Render(rig, {pose}, 0.5, &rng);
  const RigidObject& object = rig.calibration.objects[0];
  int checked = 0;
  for (size_t c = 0; c < dets.size(); ++c)
    for (const auto& obs : dets[c]) {
      const auto local = MarkerCorners(0.04);
      for (int l = 0; l < 4; ++l) {
        const PoseCorner corner{object.Find(obs.id)->object_from_marker * local[l], obs.corners[l],
                                static_cast<int>(c), 0};
        Eigen::Vector2d r;
        Eigen::Matrix<double, 2, 6> J;
        ASSERT_TRUE(CornerResidual(cams[c], pose.rotation.toRotationMatrix(), pose.translation,
                                   corner, &r, &J));
        for (int k = 0; k < 6; ++k) {
          const double h = 1e-6;
          Vector6d d = Vector6d::Zero();
          d(k) = h;
          Eigen::Vector2d rp, rm;
          const Rigid3d pp = ApplyPerturbation(pose, d), pm = ApplyPerturbation(pose, -d);
          ASSERT_TRUE(CornerResidual(cams[c], pp.rotation.toRotationMatrix(), pp.translation,
                                     corner, &rp, nullptr));
          ASSERT_TRUE(CornerResidual(cams[c], pm.rotation.toRotationMatrix(), pm.translation,
                                     corner, &rm, nullptr));
          const Eigen::Vector2d numeric = (rp - rm) / (2 * h);
          EXPECT_NEAR((numeric - J.col(k)).norm(), 0.0, 1e-5 * (1.0 + J.col(k).norm()))
              << "camera " << c << " marker " << obs.id << " param " << k;
        }
        ++checked;
      }
    }
  EXPECT_GT(checked, 40);
}

// EvaluatePose accumulates in camera axes; its H and g must equal sum w J^T J and sum w J^T r
// built from CornerResidual, and 2 g must be the numeric gradient of the robust cost.
TEST(Tracking, NormalEquationsMatchCornerJacobiansAndNumericGradient) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  std::vector<TrackerCamera> cams;
  for (const auto& c : rig.calibration.cameras) {
    const Rigid3d cfr = c.rig_from_camera.Inverse();
    cams.push_back({c.camera, cfr.rotation.toRotationMatrix(), cfr.translation});
  }
  const Rigid3d truth = synth::TruthPose(rig, 0, 2.1);
  std::mt19937_64 rng(4);
  const PerCamera dets = synth::Render(rig, {truth}, 0.5, &rng);
  std::vector<PoseCorner> corners;
  const auto local = MarkerCorners(0.04);
  for (size_t c = 0; c < dets.size(); ++c)
    for (const auto& obs : dets[c])
      for (int l = 0; l < 4; ++l)
        corners.push_back({rig.calibration.objects[0].Find(obs.id)->object_from_marker * local[l],
                           obs.corners[l], static_cast<int>(c), 0});
  Vector6d off;
  off << 0.01, -0.02, 0.015, 0.004, -0.003, 0.005;  // away from the minimum, Huber active
  const Rigid3d pose = ApplyPerturbation(truth, off);
  TrackerOptions options;
  options.loss_px = 1.0;
  PoseEvaluation eval;
  EvaluatePose(cams, corners, {}, pose, options, true, &eval);
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  int huber_active = 0;
  for (const PoseCorner& c : corners) {
    Eigen::Vector2d r;
    Eigen::Matrix<double, 2, 6> J;
    ASSERT_TRUE(CornerResidual(cams[c.camera], pose.rotation.toRotationMatrix(), pose.translation,
                               c, &r, &J));
    const LossValue l = EvaluateLoss(options.loss, options.loss_px, r.squaredNorm());
    huber_active += l.weight < 1.0;
    H += l.weight * J.transpose() * J;
    g += l.weight * J.transpose() * r;
  }
  EXPECT_GT(huber_active, 10);
  EXPECT_LT((eval.H - H).norm(), 1e-9 * H.norm());
  EXPECT_LT((eval.g - g).norm(), 1e-9 * g.norm());
  for (int k = 0; k < 6; ++k) {
    const double h = 1e-7;
    Vector6d d = Vector6d::Zero();
    d(k) = h;
    PoseEvaluation ep, em;
    EvaluatePose(cams, corners, {}, ApplyPerturbation(pose, d), options, false, &ep);
    EvaluatePose(cams, corners, {}, ApplyPerturbation(pose, -d), options, false, &em);
    EXPECT_NEAR((ep.cost - em.cost) / (2 * h), 2.0 * eval.g(k), 1e-5 * eval.g.norm()) << k;
  }
}

TEST(Tracking, PerturbationRoundTrips) {
  const Rigid3d a =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.3, -0.2, 1.1), Eigen::Vector3d(1, 2, 3));
  Vector6d d;
  d << 0.1, -0.05, 0.2, 0.01, 0.02, -0.03;
  const Rigid3d b = ApplyPerturbation(a, d);
  EXPECT_LT((PerturbationBetween(a, b) - d).norm(), 1e-12);
  // Rotation about the object origin: the origin only moves by v.
  EXPECT_LT((b.translation - a.translation - d.tail<3>()).norm(), 1e-15);
}

// 300 noisy solves at one pose: the sample covariance of the errors (same parametrisation) must
// match the reported covariance (mean over solves) within 30% on traces and diagonals.
TEST(Tracking, CovarianceMatchesSpreadOfRepeatedSolves) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  const Rigid3d truth = synth::TruthPose(rig, 0, 0.8);
  std::mt19937_64 rng(99);
  ObjectTracker tracker(rig.calibration, 0, {});
  const int n = 300;
  Matrix6d sample = Matrix6d::Zero(), predicted = Matrix6d::Zero();
  Vector6d mean = Vector6d::Zero();
  std::vector<Vector6d> errors;
  for (int i = 0; i < n; ++i) {
    const PerCamera dets = synth::Render(rig, {truth}, 0.4, &rng);
    tracker.Reset();
    const TrackSummary s = tracker.Track(dets, 0);
    ASSERT_TRUE(s.has_pose);
    errors.push_back(PerturbationBetween(truth, s.rig_from_object));
    mean += errors.back() / n;
    predicted += s.covariance / n;
  }
  for (const Vector6d& e : errors) sample += (e - mean) * (e - mean).transpose() / (n - 1);
  auto ratio = [](double a, double b) { return a / b; };
  EXPECT_NEAR(ratio(sample.topLeftCorner<3, 3>().trace(), predicted.topLeftCorner<3, 3>().trace()),
              1.0, 0.3);
  EXPECT_NEAR(
      ratio(sample.bottomRightCorner<3, 3>().trace(), predicted.bottomRightCorner<3, 3>().trace()),
      1.0, 0.3);
  for (int k = 0; k < 6; ++k)
    EXPECT_NEAR(ratio(sample(k, k), predicted(k, k)), 1.0, 0.3) << "diag " << k;
  // Unbiased: mean error well inside one standard deviation of a single solve.
  for (int k = 0; k < 6; ++k) EXPECT_LT(std::abs(mean(k)), 0.3 * std::sqrt(predicted(k, k)));
}

}  // namespace
}  // namespace mct
