// The daemon's latency statistics (daemon/latency_histogram.h, daemon/stats.h), and the
// auto-heal's worker (daemon/camera_healer.h) fed the way the tracker thread feeds it (here, so
// that the CI's TSan stage runs its hand-off between two threads).
#include <gtest/gtest.h>

#include <chrono>
#include <random>
#include <thread>
#include <vector>

#include "config/calibration_io.h"
#include "core/base/content_id.h"
#include "core/base/input_file.h"
#include "daemon/camera_healer.h"
#include "daemon/latency_histogram.h"
#include "daemon/stats.h"
#include "tests/support/config_temp_dir.h"
#include "tests/support/tracking_synth.h"

namespace mct::daemon {
namespace {

TEST(LatencyHistogram, EmptyIsZero) {
  LatencyHistogram h;
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.QuantileNs(0.5), 0);
  EXPECT_EQ(h.QuantileNs(0.99), 0);
}

// Against sorted samples: within one bin (10 us) of the exact order statistic.
TEST(LatencyHistogram, QuantilesMatchSortedSamples) {
  std::mt19937 rng(7);
  std::lognormal_distribution<double> ms(0.5, 0.6);
  LatencyHistogram h;
  std::vector<int64_t> v;
  for (int i = 0; i < 20000; ++i) {
    const int64_t ns = static_cast<int64_t>(ms(rng) * 1e6);
    v.push_back(ns);
    h.Add(ns);
  }
  std::sort(v.begin(), v.end());
  for (const double q : {0.5, 0.9, 0.99, 0.999}) {
    const int64_t exact = v[static_cast<size_t>(q * v.size() + 0.5) - 1];
    EXPECT_NEAR(h.QuantileNs(q), exact, LatencyHistogram::kBinNs) << "q " << q;
  }
  EXPECT_EQ(h.QuantileNs(1.0), v.back());
  EXPECT_EQ(h.max_ns(), v.back());
  EXPECT_EQ(h.count(), v.size());
}

// A stall beyond the range is kept as the maximum, and the top quantile reports it.
TEST(LatencyHistogram, OutOfRangeValuesAreClamped) {
  LatencyHistogram h;
  for (int i = 0; i < 99; ++i) h.Add(1'000'000);
  h.Add(5 * LatencyHistogram::kMaxNs);
  h.Add(-5);  // a clock step: counted in the first bin, never out of bounds
  EXPECT_EQ(h.count(), 101u);
  EXPECT_EQ(h.QuantileNs(0.5), 1'000'000 + LatencyHistogram::kBinNs);
  EXPECT_EQ(h.QuantileNs(1.0), 5 * LatencyHistogram::kMaxNs);
}

TEST(RollingStats, WindowHoldsTheLatestValues) {
  RollingStats s(4);
  for (int i = 1; i <= 6; ++i) s.Add(i);
  const auto p = s.TakeWindow();
  EXPECT_EQ(p.count, 4);
  EXPECT_EQ(p.max, 6.0);
  EXPECT_EQ(s.TakeWindow().count, 0);
}

// The reference camera of a 4-camera synthetic rig moved 10 mm / 1 deg at set 100 (60 Hz, 0.15 px
// corner noise): found, left out, re-solved on the worker, applied in place (the camera back in
// the poses, no new alarm), within 1 mm / 0.1 deg of its new pose; the healed file written next
// to the installed one (which is unchanged) and readable as a calibration.
TEST(CameraHealer, HealsTheMovedReferenceCameraAndWritesTheHealedFile) {
  synth::TrackingSynthOptions so;
  so.num_cameras = 4;
  so.radius = 1.0;
  const synth::TrackingRig rig = synth::MakeTrackingRig(so);
  synth::TrackingRig moved = rig;
  const int k = 0;
  Rigid3d& p = moved.calibration.cameras[k].rig_from_camera;
  p = p * Rigid3d(Eigen::Quaterniond(
                      Eigen::AngleAxisd(M_PI / 180.0, Eigen::Vector3d(1, 1, 0).normalized())),
                  Eigen::Vector3d(0.01, 0.0, 0.0));
  testing::ConfigTempDir dir;
  const std::string installed = dir.File("calibration.yaml");
  ASSERT_TRUE(WriteCalibration(installed, rig.calibration).ok());
  const auto bytes = ReadInputFile(installed, kMaxConfigFileBytes);
  ASSERT_TRUE(bytes.ok());
  auto snap = std::make_shared<RigSnapshot>();
  snap->calibration = rig.calibration;
  for (size_t c = 0; c < rig.calibration.cameras.size(); ++c)
    snap->calibration_index.push_back(static_cast<int>(c));
  snap->calibration_id = ContentId(*bytes);

  TrackerOptions options;
  options.bump_detector.warmup_samples = 60;
  options.auto_heal = true;
  auto tracker = MultiObjectTracker::Create(rig.calibration, options);
  ASSERT_TRUE(tracker.ok());
  CameraHealer healer(options.heal, installed, snap);
  healer.Start();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 0.15);
  std::vector<TrackSummary> out;
  int healed_at = -1, suspect_at = -1, alarms_after = 0;
  Rigid3d healed;
  const auto start = std::chrono::steady_clock::now();
  for (int f = 0; f < 2000; ++f) {
    const double t_s = f / 60.0;
    const Rigid3d truth = synth::TruthPose(rig, 0, t_s);
    synth::PerCamera dets = synth::Render(rig, {truth}, 0.0, &rng);
    if (f >= 100) dets[k] = synth::Render(moved, {truth}, 0.0, &rng)[k];
    for (auto& cam : dets)
      for (MarkerObservation& o : cam)
        for (auto& uv : o.corners) uv += Eigen::Vector2d(n(rng), n(rng));
    tracker->Track(dets, static_cast<int64_t>(t_s * 1e9), &out);
    if (suspect_at < 0 && tracker->bump_detector().suspect(k)) suspect_at = f;
    healer.Observe(*tracker, dets, out);
    int camera = -1;
    if (healer.TakeHealed(&camera, &healed)) {
      EXPECT_EQ(camera, k);
      tracker->Heal(camera, healed);
      healed_at = f;
    }
    if (healed_at >= 0 && f > healed_at && tracker->bump_detector().suspect(k)) ++alarms_after;
    if (healed_at >= 0 && f > healed_at + 300) break;
    // The worker's solve takes ~1 ms: give it the time a 60 Hz stream would.
    if (suspect_at >= 0 && healed_at < 0)
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    if (std::chrono::steady_clock::now() - start > std::chrono::seconds(60)) break;
  }
  healer.Stop();
  ASSERT_GE(suspect_at, 100);
  ASSERT_GE(healed_at, suspect_at) << "not healed";
  const Rigid3d& truth = moved.calibration.cameras[k].rig_from_camera;
  const double mm = 1e3 * (healed.translation - truth.translation).norm();
  const double deg = RotationAngleBetween(healed, truth) * 180.0 / M_PI;
  std::printf("suspect at set %d, healed at set %d: %.3f mm, %.4f deg from the new pose\n",
              suspect_at, healed_at, mm, deg);
  EXPECT_LT(mm, 1.0);
  EXPECT_LT(deg, 0.1);
  EXPECT_EQ(alarms_after, 0);
  EXPECT_FALSE(tracker->excluded(k));
  EXPECT_TRUE(out[0].has_pose);
  EXPECT_EQ(out[0].cameras, 4);  // the healed camera in the poses again
  // The installed file unchanged, the healed one next to it, readable, with its record.
  const auto after = ReadInputFile(installed, kMaxConfigFileBytes);
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(*after, *bytes);
  const std::string healed_path = HealedCalibrationPath(installed);
  EXPECT_EQ(healed_path, dir.File("calibration.healed.yaml"));
  auto file = ReadCalibration(healed_path);
  ASSERT_TRUE(file.ok()) << file.error().message;
  EXPECT_TRUE(file->rig_frame_kept);
  EXPECT_LT((file->cameras[k].rig_from_camera.translation - healed.translation).norm(), 1e-6);
  const auto text = ReadInputFile(healed_path, kMaxConfigFileBytes);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->rfind("# Healed by mctrackd", 0), 0u);
  EXPECT_NE(text->find(rig.calibration.cameras[k].camera.id + " moved "), std::string::npos);
}

}  // namespace
}  // namespace mct::daemon
