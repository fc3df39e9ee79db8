// ObjectTracker / MultiObjectTracker::PredictMarkerCorners against the synthetic renderer: the
// predicted corners of the next frame set match the noise-free projections, the visible set
// matches the renderer's (facing + inside the image), nothing without a trustworthy pose.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "core/tracking/multi_tracker.h"
#include "core/tracking/tracker.h"
#include "tests/support/tracking_synth.h"

namespace mct {
namespace {

using synth::PerCamera;

constexpr int64_t kFrameNs = 16'666'667;  // 60 Hz

// The renderer keeps markers with facing cos >= min_facing_cos and corners in (2, size - 3):
// the same rule as the prediction with these options.
TrackerOptions MatchingOptions(const synth::TrackingSynthOptions& o) {
  TrackerOptions options;
  options.prediction_min_facing_cos = o.min_facing_cos;
  options.prediction_margin_px = 2.0;
  return options;
}

// True if marker `id` is within `px` of the renderer's image limits or `dcos` of its facing
// limit at the true pose (where a small prediction error may flip visibility).
bool Borderline(const synth::TrackingRig& rig, const Rigid3d& rig_from_object, int camera, int id,
                double px, double dcos) {
  const CalibratedCamera& cc = rig.calibration.cameras[camera];
  const MarkerPlacement* m = rig.calibration.objects[0].Find(id);
  const Rigid3d cfm = cc.rig_from_camera.Inverse() * rig_from_object * m->object_from_marker;
  const double cos = -(cfm.rotation * Eigen::Vector3d::UnitZ()).dot(cfm.translation.normalized());
  if (std::abs(cos - rig.options.min_facing_cos) < dcos) return true;
  for (const Eigen::Vector3d& corner : MarkerCorners(m->size)) {
    Eigen::Vector2d uv;
    if (!Project(cc.camera, cfm * corner, &uv)) return true;
    if (std::abs(uv.x() - 2) < px || std::abs(uv.y() - 2) < px ||
        std::abs(uv.x() - (cc.camera.width - 3)) < px ||
        std::abs(uv.y() - (cc.camera.height - 3)) < px)
      return true;
  }
  return false;
}

TEST(TrackingPrediction, NextFrameCornersMatchRenderedProjections) {
  synth::TrackingSynthOptions o;
  o.min_facing_cos = 0.1;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  ObjectTracker tracker(rig.calibration, 0, MatchingOptions(o));
  std::mt19937_64 rng(31);
  std::vector<MarkerPrediction> predicted;
  predicted.reserve(8);
  int matched = 0, borderline = 0;
  double max_err = 0.0;
  for (int f = 0; f < 90; ++f) {
    const Rigid3d truth = synth::TruthPose(rig, 0, f * kFrameNs * 1e-9);
    ASSERT_TRUE(tracker.Track(synth::Render(rig, {truth}, 0.1, &rng), f * kFrameNs).has_pose);
    if (f < 2) continue;  // constant velocity needs two poses
    const int64_t t_next = (f + 1) * kFrameNs;
    const Rigid3d next = synth::TruthPose(rig, 0, t_next * 1e-9);
    const PerCamera exact = synth::Render(rig, {next}, 0.0, &rng);
    for (int c = 0; c < 5; ++c) {
      tracker.PredictMarkerCorners(t_next, c, &predicted);
      for (const MarkerPrediction& p : predicted) {
        const MarkerObservation* obs = nullptr;
        for (const MarkerObservation& e : exact[c])
          if (e.id == p.id) obs = &e;
        if (!obs) {
          EXPECT_TRUE(Borderline(rig, next, c, p.id, 1.0, 0.01))
              << f << " cam " << c << " id " << p.id << " not visible";
          ++borderline;
          continue;
        }
        ++matched;
        for (int l = 0; l < 4; ++l)
          max_err = std::max(max_err, (p.corners[l] - obs->corners[l]).norm());
      }
      for (const MarkerObservation& e : exact[c]) {
        bool found = false;
        for (const MarkerPrediction& p : predicted) found = found || p.id == e.id;
        if (!found) {
          EXPECT_TRUE(Borderline(rig, next, c, e.id, 1.0, 0.01))
              << f << " cam " << c << " id " << e.id << " missed";
          ++borderline;
        }
      }
    }
  }
  EXPECT_GT(matched, 88 * 5);  // ~1-3 markers per camera
  EXPECT_LE(borderline, matched / 50);
  // Noise 0.1 px and constant velocity over 16 ms: well below a pixel.
  EXPECT_LT(max_err, 0.5);
  std::printf("matched %d, borderline %d, max corner error %.3f px\n", matched, borderline,
              max_err);
}

TEST(TrackingPrediction, NothingWithoutATrustworthyPose) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  TrackerOptions options;
  options.lost_after_frames = 2;
  ObjectTracker tracker(rig.calibration, 0, options);
  std::vector<MarkerPrediction> out(3);
  tracker.PredictMarkerCorners(0, 0, &out);
  EXPECT_TRUE(out.empty());  // searching
  std::mt19937_64 rng(2);
  const Rigid3d truth = synth::TruthPose(rig, 0, 0.0);
  ASSERT_TRUE(tracker.Track(synth::Render(rig, {truth}, 0.1, &rng), 0).has_pose);
  int total = 0;
  for (int c = 0; c < 5; ++c) {
    tracker.PredictMarkerCorners(kFrameNs, c, &out);
    total += static_cast<int>(out.size());
  }
  EXPECT_GT(total, 5);
  tracker.PredictMarkerCorners(kFrameNs, 5, &out);  // no such camera
  EXPECT_TRUE(out.empty());
  tracker.PredictMarkerCorners(kFrameNs, -1, &out);
  EXPECT_TRUE(out.empty());
  const PerCamera none(5);
  tracker.Track(none, kFrameNs);  // coasting: still predicted
  ASSERT_EQ(tracker.state(), TrackState::kTracking);
  total = 0;
  for (int c = 0; c < 5; ++c) {
    tracker.PredictMarkerCorners(2 * kFrameNs, c, &out);
    total += static_cast<int>(out.size());
  }
  EXPECT_GT(total, 5);
  tracker.Track(none, 2 * kFrameNs);
  ASSERT_EQ(tracker.state(), TrackState::kLost);
  for (int c = 0; c < 5; ++c) {
    tracker.PredictMarkerCorners(3 * kFrameNs, c, &out);
    EXPECT_TRUE(out.empty());
  }
}

TEST(TrackingPrediction, MultiObjectGathersEveryObject) {
  synth::TrackingSynthOptions o;
  o.num_objects = 2;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  auto multi = MultiObjectTracker::Create(rig.calibration, {});
  ASSERT_TRUE(multi.ok());
  std::mt19937_64 rng(8);
  std::vector<TrackSummary> summaries;
  const std::vector<Rigid3d> truth = {synth::TruthPose(rig, 0, 0.0), synth::TruthPose(rig, 1, 0.0)};
  multi->Track(synth::Render(rig, truth, 0.1, &rng), 0, &summaries);
  ASSERT_TRUE(summaries[0].has_pose && summaries[1].has_pose);
  std::vector<MarkerPrediction> all, one;
  bool both = false;
  for (int c = 0; c < 5; ++c) {
    multi->PredictMarkerCorners(kFrameNs, c, &all);
    std::vector<MarkerPrediction> expected;
    for (int k = 0; k < 2; ++k) {
      multi->object(k).PredictMarkerCorners(kFrameNs, c, &one);
      for (const MarkerPrediction& p : one) EXPECT_TRUE(multi->object(k).HasMarker(p.id));
      expected.insert(expected.end(), one.begin(), one.end());
    }
    ASSERT_EQ(all.size(), expected.size());
    bool objects[2] = {false, false};
    for (size_t i = 0; i < all.size(); ++i) {
      EXPECT_EQ(all[i].id, expected[i].id);
      EXPECT_EQ(all[i].corners, expected[i].corners);
      objects[all[i].id / 10] = true;
    }
    both = both || (objects[0] && objects[1]);
  }
  EXPECT_TRUE(both);
}

// A point far outside the field of view whose radtan polynomial folds back into the image must
// not be predicted.
TEST(TrackingPrediction, FieldOfViewExcludesFoldedProjections) {
  Camera cam;
  cam.id = "wide";
  cam.width = 640;
  cam.height = 480;
  cam.params = {500.0, 500.0, 320.0, 240.0, -0.1, 0.0, 0.0, 0.0, 0.0};
  const double r2 = FieldOfViewR2(cam);
  ASSERT_TRUE(std::isfinite(r2));
  // Image corner radius |(320, 240)| / 500 = 0.8, undistorted outwards (barrel), x 1.1^2.
  EXPECT_GT(r2, 1.21 * 0.8 * 0.8);
  EXPECT_LT(r2, 1.21 * 1.2 * 1.2);
  // x = 3 (72 deg): x (1 - 0.1 x^2) = 0.3 maps it back inside the image, at u = 470.
  Eigen::Vector2d uv;
  ASSERT_TRUE(Project(cam, Eigen::Vector3d(3.0, 0.0, 1.0), &uv));
  EXPECT_NEAR(uv.x(), 470.0, 1e-9);
  EXPECT_GT(3.0 * 3.0, r2);
}

}  // namespace
}  // namespace mct
