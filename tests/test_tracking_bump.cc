// Bumped-camera detection (core/tracking/bump_detector.h, ObjectTracker::AppendLeaveOneOut) on
// synthetic corners: 4 cameras at 1 m, 60 Hz. A camera (also the reference camera) rendered from
// a moved pose while the tracker keeps the old calibration must be flagged within 2 s and left
// out of the fused pose; an unmoved rig over 10 minutes of sets, with changing noise, marker
// size and the odd gross corner error, must raise no alarm.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "core/tracking/camera_heal.h"
#include "core/tracking/multi_tracker.h"
#include "tests/support/sanitizer.h"
#include "tests/support/tracking_synth.h"

namespace mct {
namespace {

constexpr int64_t kFrameNs = 16'666'667;  // 60 Hz
constexpr double kDeg = M_PI / 180.0;

synth::TrackingSynthOptions Rig4(double marker_size) {
  synth::TrackingSynthOptions o;
  o.num_cameras = 4;
  o.radius = 1.0;
  o.marker_size = marker_size;
  return o;
}

// rig_from_camera of camera k moved by `mm` along a random direction and turned by `deg` about
// a random axis, both in the camera's frame.
synth::TrackingRig Moved(const synth::TrackingRig& rig, int k, double mm, double deg,
                         std::mt19937_64* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d dir = Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
  const Eigen::Vector3d axis = Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
  synth::TrackingRig moved = rig;
  Rigid3d& p = moved.calibration.cameras[k].rig_from_camera;
  p = p * Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, axis)), 1e-3 * mm * dir);
  return moved;
}

// Corner noise of camera c at time t: `noise_px`, or with `varying` between 0.5x and 1.5x of it,
// slowly and differently per camera (blur, light); gross_rate: per detection, the chance of
// one corner off by 3-8 px (a wrong edge).
struct Imaging {
  double noise_px = 0.15;
  bool varying = false;
  double gross_rate = 0.0;
};

synth::PerCamera RenderAt(const synth::TrackingRig& rig, const Rigid3d& pose, double t_s,
                          const Imaging& im, std::mt19937_64* rng) {
  synth::PerCamera dets = synth::Render(rig, {pose}, 0.0, rng);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (size_t c = 0; c < dets.size(); ++c) {
    const double s =
        im.noise_px * (im.varying ? 1.0 + 0.5 * std::sin(2 * M_PI * t_s / (47.0 + 13.0 * c)) : 1.0);
    for (MarkerObservation& obs : dets[c]) {
      for (auto& uv : obs.corners) uv += s * Eigen::Vector2d(n(*rng), n(*rng));
      if (u(*rng) < im.gross_rate)
        obs.corners[static_cast<int>(u(*rng) * 4) % 4] +=
            (3.0 + 5.0 * u(*rng)) * Eigen::Vector2d(n(*rng), n(*rng)).normalized();
    }
  }
  return dets;
}

struct RunResult {
  double latency_s = -1.0;    // first suspect set after the move; -1: never
  int alarms = 0;             // alarms of the cameras that did not move
  double after_rms_mm = 0.0;  // position error RMS over the sets from detection + 0.1 s on
  int after_sets = 0;
  double solve_us_p50 = 0.0, solve_us_p99 = 0.0;
};

// frames at 60 Hz; from move_frame on (if >= 0) camera k is rendered from `moved`.
RunResult Simulate(const synth::TrackingRig& rig, const synth::TrackingRig& moved, int k,
                   int move_frame, int frames, const Imaging& im, bool detector, uint64_t seed,
                   int error_from_frame, bool drop_k = false) {
  TrackerOptions options;
  options.bump_detector.enabled = detector;
  auto tracker = MultiObjectTracker::Create(rig.calibration, options);
  EXPECT_TRUE(tracker.ok());
  std::mt19937_64 rng(seed);
  // The moved camera's renders draw from their own generator: every other camera gets the same
  // noise draws in every run of a case, so the runs compare poses, not noise samples.
  std::mt19937_64 moved_rng(seed + 1'000'003);
  std::vector<TrackSummary> out;
  std::vector<double> solve_us;
  RunResult r;
  double sq = 0.0;
  for (int f = 0; f < frames; ++f) {
    const double t_s = f * kFrameNs * 1e-9;
    const Rigid3d truth = synth::TruthPose(rig, 0, t_s);
    synth::PerCamera dets = RenderAt(rig, truth, t_s, im, &rng);
    if (move_frame >= 0 && f >= move_frame)
      dets[k] = RenderAt(moved, truth, t_s, im, &moved_rng)[k];
    if (drop_k && f >= error_from_frame) dets[k].clear();
    const auto t0 = std::chrono::steady_clock::now();
    tracker->Track(dets, f * kFrameNs, &out);
    solve_us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    // A pose for every set, except where the moved camera is still in the solve: without the
    // detector (the baseline it is measured against) and, with it, from the move until the set
    // that flags it (excluded from the next one on): the tracker's own RMS gate may drop those.
    const bool unflagged = move_frame >= 0 && f >= move_frame && (!detector || r.latency_s < 0);
    if (!unflagged) {
      EXPECT_TRUE(out[0].has_pose) << f;
    }
    if (detector) {
      const BumpDetector& b = tracker->bump_detector();
      if (move_frame >= 0 && f >= move_frame && b.suspect(k) && r.latency_s < 0)
        r.latency_s = (f - move_frame) * kFrameNs * 1e-9;
      if (f == frames - 1)
        for (int c = 0; c < b.num_cameras(); ++c)
          if (c != k || move_frame < 0) r.alarms += static_cast<int>(b.health(c).alarms);
    }
    if (f >= error_from_frame && out[0].has_pose) {
      sq += (out[0].rig_from_object.translation - truth.translation).squaredNorm();
      ++r.after_sets;
    }
  }
  r.after_rms_mm = r.after_sets > 0 ? 1e3 * std::sqrt(sq / r.after_sets) : 0.0;
  std::sort(solve_us.begin(), solve_us.end());
  r.solve_us_p50 = solve_us[solve_us.size() / 2];
  r.solve_us_p99 = solve_us[solve_us.size() * 99 / 100];
  return r;
}

TEST(TrackingBump, OptionsCheck) {
  BumpDetectorOptions o;
  EXPECT_TRUE(o.Check());
  std::string why;
  o.threshold = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("threshold"), std::string::npos);
  o = {};
  o.max_baseline_px = 0.05;  // below min_baseline_px
  EXPECT_FALSE(o.Check());
  o = {};
  o.warmup_samples = 0;
  EXPECT_FALSE(o.Check());
  TrackerOptions t;
  t.bump_detector.drift = -1.0;
  EXPECT_FALSE(t.Check());
}

// The CUSUM alone: a step of 5 baselines is flagged after threshold / max_increment samples, the
// change point is the step, and the camera clears after clear_after_s back at the baseline.
TEST(TrackingBump, CusumStepAndHysteresis) {
  BumpDetectorOptions o;
  o.warmup_samples = 10;
  BumpDetector d(2, o);
  int64_t t = 0;
  auto update = [&](int c, double e) {
    d.Update(c, e, t);
    d.EndSet();
    t += kFrameNs;
  };
  for (int i = 0; i < 10; ++i) update(0, 0.2);
  EXPECT_EQ(d.health(0).state, CameraHealthState::kOk);
  EXPECT_DOUBLE_EQ(d.health(0).baseline_px, 0.2);
  EXPECT_EQ(d.health(1).state, CameraHealthState::kWarmingUp);  // no sample: no verdict
  const int64_t step = t;
  int n = 0;
  for (; n < 100 && !d.suspect(0); ++n) update(0, 2.0);
  EXPECT_EQ(n, static_cast<int>(std::ceil(o.threshold / o.max_increment)));
  EXPECT_EQ(d.health(0).suspect_since_ns, step);
  // Back to the baseline: suspect for clear_after_s, then ok.
  const int64_t back = t;
  while (d.suspect(0) && t < back + 10'000'000'000) update(0, 0.2);
  EXPECT_FALSE(d.suspect(0));
  EXPECT_NEAR((t - back) * 1e-9, o.clear_after_s, 0.05);
  EXPECT_EQ(d.health(0).alarms, 1u);
}

struct MoveCase {
  int camera;
  double mm, deg, noise_px, marker_size;
};

// 2 mm / 0.2 deg at 1 m, random directions, the reference camera and another, two noise levels
// and marker sizes: flagged within 2 s, no other camera flagged, and the fused pose from the
// others as accurate as the unmoved rig's (the same frames without the move), while without
// the detector the moved camera biases it.
TEST(TrackingBump, SmallMoveFlaggedAndExcluded) {
  const MoveCase cases[] = {{0, 2.0, 0.2, 0.1, 0.04},
                            {0, 2.0, 0.2, 0.2, 0.03},
                            {2, 2.0, 0.2, 0.15, 0.05},
                            {1, 10.0, 1.0, 0.2, 0.04}};
  constexpr int kMove = 600;               // 10 s: after the warm-up
  constexpr int kFrames = kMove + 4 * 60;  // 4 s after the move
  constexpr int kErrorFrom = kMove + 150;  // accuracy from 2.5 s after the move on
  uint64_t seed = 1;
  for (const MoveCase& m : cases) {
    const synth::TrackingRig rig = synth::MakeTrackingRig(Rig4(m.marker_size));
    std::mt19937_64 rng(100 + seed);
    const synth::TrackingRig moved = Moved(rig, m.camera, m.mm, m.deg, &rng);
    Imaging im;
    im.noise_px = m.noise_px;
    const RunResult with =
        Simulate(rig, moved, m.camera, kMove, kFrames, im, true, seed, kErrorFrom);
    const RunResult still = Simulate(rig, moved, m.camera, -1, kFrames, im, true, seed, kErrorFrom);
    const RunResult blind =
        Simulate(rig, moved, m.camera, kMove, kFrames, im, false, seed, kErrorFrom);
    // The best the others can do: the unmoved rig without the camera.
    const RunResult without_k =
        Simulate(rig, moved, m.camera, -1, kFrames, im, false, seed, kErrorFrom, true);
    std::printf(
        "cam%d %.0f mm %.1f deg noise %.2f px marker %.0f mm: latency %.3f s, error %.3f mm "
        "(unmoved %.3f, unmoved without cam%d %.3f, no detector %.3f)\n",
        m.camera, m.mm, m.deg, m.noise_px, 1e3 * m.marker_size, with.latency_s, with.after_rms_mm,
        still.after_rms_mm, m.camera, without_k.after_rms_mm, blind.after_rms_mm);
    EXPECT_GE(with.latency_s, 0.0) << "cam" << m.camera << " never flagged";
    EXPECT_LE(with.latency_s, 2.0);
    EXPECT_EQ(with.alarms, 0);
    EXPECT_EQ(still.alarms, 0);
    EXPECT_LT(still.latency_s, 0.0);
    // The pose from the other 3 cameras: as accurate as the unmoved rig without that camera
    // (the same noise draws), and within 2x of the 4 cameras' (sqrt(4/3) if they were alike).
    EXPECT_LT(with.after_rms_mm, 1.1 * without_k.after_rms_mm);
    EXPECT_LT(with.after_rms_mm, 2.0 * still.after_rms_mm);
    EXPECT_GT(blind.after_rms_mm, with.after_rms_mm);
    ++seed;
  }
}

// A moved camera that springs back clears (after clear_after_s) and rejoins the solve.
TEST(TrackingBump, MovedBackClears) {
  const synth::TrackingRig rig = synth::MakeTrackingRig(Rig4(0.04));
  std::mt19937_64 rng(7);
  const synth::TrackingRig moved = Moved(rig, 1, 5.0, 0.5, &rng);
  TrackerOptions options;
  auto tracker = MultiObjectTracker::Create(rig.calibration, options);
  ASSERT_TRUE(tracker.ok());
  std::vector<TrackSummary> out;
  const Imaging im;
  bool flagged = false;
  int cleared_at = -1;
  for (int f = 0; f < 60 * 20 && cleared_at < 0; ++f) {
    const double t_s = f * kFrameNs * 1e-9;
    const Rigid3d truth = synth::TruthPose(rig, 0, t_s);
    synth::PerCamera dets = RenderAt(rig, truth, t_s, im, &rng);
    const bool is_moved = f >= 600 && f < 720;  // 2 s moved, then back
    if (is_moved) dets[1] = RenderAt(moved, truth, t_s, im, &rng)[1];
    const bool suspect = tracker->bump_detector().suspect(1);  // excluded from this set's solve
    tracker->Track(dets, f * kFrameNs, &out);
    EXPECT_EQ(tracker->bump_detector().health(0).alarms +
                  tracker->bump_detector().health(2).alarms +
                  tracker->bump_detector().health(3).alarms,
              0u);
    if (suspect) {
      flagged = true;
      EXPECT_GT(out[0].excluded_detections, 0) << f;
    }
    if (flagged && !suspect) cleared_at = f;
  }
  ASSERT_TRUE(flagged);
  ASSERT_GE(cleared_at, 720);
  EXPECT_NEAR((cleared_at - 720) / 60.0, options.bump_detector.clear_after_s, 0.5);
}

// 10 minutes at 60 Hz (36,000 sets) of an unmoved rig, noise varying 0.5x-1.5x per camera over
// time, 3 cm markers and 1 in 500 detections with a gross corner error: no alarm. Also the
// solve-time cost of the detector (printed; the benchmark is docs/benchmarks.md).
TEST(TrackingBump, NoFalseAlarmOverTenMinutes) {
  const synth::TrackingRig rig = synth::MakeTrackingRig(Rig4(0.03));
  Imaging im;
  im.noise_px = 0.15;
  im.varying = true;
  im.gross_rate = 0.002;
  // The CI's ASan stage (code ~10x slower, docs/ci.md budget) runs the first 100 s only.
  const int kFrames = testing::UnderSanitizer() ? 6'000 : 36'000;
  const RunResult with = Simulate(rig, rig, 0, -1, kFrames, im, true, 42, 0);
  const RunResult without = Simulate(rig, rig, 0, -1, 6'000, im, false, 42, 0);
  std::printf("%d sets: %d alarms; solve p50/p99 %.1f/%.1f us with, %.1f/%.1f us without\n",
              kFrames, with.alarms, with.solve_us_p50, with.solve_us_p99, without.solve_us_p50,
              without.solve_us_p99);
  EXPECT_EQ(with.alarms, 0);
  EXPECT_LT(with.latency_s, 0.0);
}

// --- Auto-heal (core/tracking/camera_heal.h): camera k moved 10 mm / 1 deg; the object tracked
// with k excluded (as the bump detector leaves it out); k's detections with those poses are the
// heal's input, fit on the first sets and validated on later ones.
struct HealData {
  std::vector<HealDetection> fit, validation;
};

HealData CollectHeal(const synth::TrackingRig& rig, const synth::TrackingRig& moved, int k,
                     int sets, int validation_sets, uint64_t seed,
                     const synth::TrackingRig* validation_rig = nullptr) {
  TrackerOptions options;
  options.bump_detector.enabled = false;
  auto tracker = MultiObjectTracker::Create(rig.calibration, options);
  EXPECT_TRUE(tracker.ok());
  std::vector<char> excluded(rig.calibration.cameras.size(), 0);
  excluded[k] = 1;
  tracker->object(0).SetExcludedCameras(excluded);
  std::mt19937_64 rng(seed);
  std::vector<TrackSummary> out;
  HealData data;
  const Imaging im;  // 0.15 px
  for (int f = 0; f < sets + validation_sets; ++f) {
    const double t_s = f * kFrameNs * 1e-9;
    const Rigid3d truth = synth::TruthPose(rig, 0, t_s);
    synth::PerCamera dets = RenderAt(rig, truth, t_s, im, &rng);
    const synth::TrackingRig& now = f >= sets && validation_rig ? *validation_rig : moved;
    dets[k] = RenderAt(now, truth, t_s, im, &rng)[k];
    tracker->Track(dets, f * kFrameNs, &out);
    if (!out[0].has_pose) continue;
    for (const MarkerObservation& obs : dets[k])
      (f < sets ? data.fit : data.validation)
          .push_back({0, obs.id, out[0].rig_from_object, obs.corners});
  }
  return data;
}

TEST(TrackingBump, HealRecoversMovedCameraAlsoTheReference) {
  const synth::TrackingRig rig = synth::MakeTrackingRig(Rig4(0.04));
  const CameraHealOptions o;
  for (const int k : {0, 1, 2, 3}) {
    std::mt19937_64 rng(40 + k);
    const synth::TrackingRig moved = Moved(rig, k, 10.0, 1.0, &rng);
    const HealData d = CollectHeal(rig, moved, k, o.fit_sets, o.validation_sets, 7 + k);
    const CameraHealSummary s =
        HealCamera(rig.calibration, k, d.fit, o.fit_sets, d.validation, o.validation_sets, 0.15, o);
    ASSERT_TRUE(s.ok) << "camera " << k << ": " << s.why;
    const Rigid3d& truth = moved.calibration.cameras[k].rig_from_camera;
    const double mm = 1e3 * (s.rig_from_camera.translation - truth.translation).norm();
    const double deg = RotationAngleBetween(s.rig_from_camera, truth) / kDeg;
    std::printf(
        "camera %d healed: moved %.2f mm, %.3f deg; %.4f mm, %.5f deg from its new true "
        "pose; residual %.2f -> %.3f px (fit %.3f px, %d detections, %d rejected)\n",
        k, s.moved_m * 1e3, s.turned_deg, mm, deg, s.before_px, s.after_px, s.fit_rms_px,
        s.fit_detections, s.rejected);
    EXPECT_LT(mm, 1.0) << k;
    EXPECT_LT(deg, 0.1) << k;
    EXPECT_NEAR(s.moved_m * 1e3, 10.0, 1.0) << k;
    EXPECT_NEAR(s.turned_deg, 1.0, 0.1) << k;
    EXPECT_GT(s.before_px, 5.0 * s.after_px) << k;
  }
}

TEST(TrackingBump, HealRefusesTooFewSetsAndBadFits) {
  const synth::TrackingRig rig = synth::MakeTrackingRig(Rig4(0.04));
  const CameraHealOptions o;
  std::mt19937_64 rng(3);
  const int k = 1;
  const synth::TrackingRig moved = Moved(rig, k, 10.0, 1.0, &rng);
  HealData d = CollectHeal(rig, moved, k, o.fit_sets, o.validation_sets, 11);
  // Too few frame sets behind the lists.
  CameraHealSummary s = HealCamera(rig.calibration, k, d.fit, o.fit_sets / 2, d.validation,
                                   o.validation_sets, 0.15, o);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.why.find("too few frame sets"), std::string::npos) << s.why;
  // A bad fit: the object poses it is given are off by a few mm and tenths of a degree, set by
  // set (as if the others had not agreed), so no one camera pose explains them.
  HealData bad = d;
  std::normal_distribution<double> n(0.0, 1.0);
  for (HealDetection& h : bad.fit)
    h.rig_from_object =
        h.rig_from_object * Rigid3d::FromAngleAxis(0.005 * Eigen::Vector3d(n(rng), n(rng), n(rng)),
                                                   0.004 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
  s = HealCamera(rig.calibration, k, bad.fit, o.fit_sets, bad.validation, o.validation_sets, 0.15,
                 o);
  EXPECT_FALSE(s.ok);
  EXPECT_TRUE(s.why.find("bad fit") != std::string::npos ||
              s.why.find("outliers") != std::string::npos)
      << s.why;
  // Not confirmed: the camera moved again between the fitted and the later sets.
  std::mt19937_64 rng2(5);
  const synth::TrackingRig again = Moved(moved, k, 5.0, 0.5, &rng2);
  d = CollectHeal(rig, moved, k, o.fit_sets, o.validation_sets, 13, &again);
  s = HealCamera(rig.calibration, k, d.fit, o.fit_sets, d.validation, o.validation_sets, 0.15, o);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.why.find("not confirmed"), std::string::npos) << s.why;
}

}  // namespace
}  // namespace mct
