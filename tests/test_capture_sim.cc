// Simulated rig backend: trigger rate, common trigger stamps, preloaded cycling with exact
// image content, per-camera delay, and "camera stops delivering -> error state".
#include <time.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <thread>

#include <gtest/gtest.h>

#include "capture/source/sim_source.h"
#include "tests/support/capture_util.h"
#include "tests/support/sanitizer.h"

namespace mct::capture {
namespace {

using testing::RecordingConsumer;

SimRigOptions Options(double fps, int preload) {
  SimRigOptions o;
  o.fps = fps;
  o.preload_frames = preload;
  o.first_frame = 10;
  o.pool.num_buffers = 6;
  o.pool.queue_capacity = 4;
  // No watchdog unless a test is about it (those set their own): a live render under a
  // sanitizer on a loaded host took over the 250 ms default, and the camera's first frame then
  // put it in the error state for good (0 frames from it in 20 s).
  o.stall_timeout_ns = 0;
  return o;
}

// At least n frames in a normal run; under a sanitizer (slow code on a shared machine) the rates
// are real-time figures, so only enough frames for the content checks are required.
size_t MinFrames(size_t n) { return mct::testing::UnderSanitizer() ? 2 : n; }

// Streams for `ms` with one recording consumer per camera; returns their records. With
// `min_frames`, streams on (up to 20 s) until every camera has delivered that many: a check of
// content, not of rate, must not depend on how fast a loaded machine renders (ASan: ~10x slower).
std::vector<std::vector<RecordingConsumer::Record>> Stream(SimRig* rig, int ms,
                                                           uint64_t min_frames = 0) {
  std::vector<std::unique_ptr<RecordingConsumer>> consumers;
  for (int k = 0; k < rig->num_cameras(); ++k)
    consumers.push_back(std::make_unique<RecordingConsumer>(&rig->camera(k)));
  EXPECT_TRUE(rig->Start().ok());
  const auto t0 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(ms));
  const auto short_of_frames = [&] {
    for (int k = 0; k < rig->num_cameras(); ++k)
      if (rig->camera(k).counters().pool.pushed < min_frames) return true;
    return false;
  };
  while (short_of_frames() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (int k = 0; k < rig->num_cameras(); ++k)
    EXPECT_NE(rig->camera(k).state(), SourceState::kError) << rig->camera(k).error_message();
  EXPECT_TRUE(rig->Stop().ok());
  std::vector<std::vector<RecordingConsumer::Record>> out;
  for (auto& c : consumers) {
    c->Finish();
    out.push_back(c->records());
  }
  return out;
}

TEST(CaptureSim, DeliversAtTheSetRateWithCommonTriggerStamps) {
  // The trigger rate is the subject: a real-time figure (under TSan 13 of 20 ticks skipped).
  if (mct::testing::UnderSanitizer()) GTEST_SKIP() << "real-time rate, MCT_SANITIZER set";
  SimRig rig(testing::FastRig3Scene(), Options(50.0, 2));
  ASSERT_TRUE(rig.Configure().ok());
  const auto rec = Stream(&rig, 700);
  const int64_t period = 20'000'000;
  std::map<uint64_t, std::vector<int64_t>> by_seq;  // sequence -> trigger stamps of cameras
  for (int k = 0; k < 3; ++k) {
    const auto& r = rec[k];
    ASSERT_GE(r.size(), MinFrames(25)) << "camera " << k;  // ~34 expected at 50 Hz in 0.7 s
    EXPECT_LE(r.size(), 37u);
    for (size_t i = 0; i < r.size(); ++i) {
      EXPECT_EQ(r[i].meta.camera_index, k);
      EXPECT_EQ(r[i].meta.width, 640);
      EXPECT_GE(r[i].meta.arrival_ns, r[i].meta.trigger_ns);
      by_seq[r[i].meta.sequence].push_back(r[i].meta.trigger_ns);
      if (i == 0) continue;
      EXPECT_GT(r[i].meta.sequence, r[i - 1].meta.sequence);
      const int64_t dt = r[i].meta.trigger_ns - r[i - 1].meta.trigger_ns;
      EXPECT_GE(dt, period);  // stamps sit on the 1/fps grid (ticks may be skipped under load)
      EXPECT_NEAR(static_cast<double>(dt % period), 0.0, 2.0) << dt;
    }
    // Every grid tick between the first and last frame was either triggered or counted as
    // skipped (the trigger thread woke too late on a loaded host).
    const int64_t ticks = (r.back().meta.trigger_ns - r.front().meta.trigger_ns) / period;
    const int64_t triggered =
        static_cast<int64_t>(r.back().meta.sequence - r.front().meta.sequence);
    EXPECT_LE(ticks - triggered, static_cast<int64_t>(rig.triggers_skipped())) << "camera " << k;
  }
  int common = 0;
  for (const auto& [seq, stamps] : by_seq) {
    if (stamps.size() != 3) continue;
    ++common;
    EXPECT_EQ(stamps[0], stamps[1]);
    EXPECT_EQ(stamps[0], stamps[2]);
  }
  EXPECT_GE(common, static_cast<int>(MinFrames(20)));
  EXPECT_EQ(rig.camera(0).counters().pool.no_free_buffer, 0u);
  EXPECT_LE(rig.triggers_skipped(), rig.triggers_sent() / 4);
}

TEST(CaptureSim, PreloadedFramesCycleWithExactContent) {
  const int K = 3;
  SimRig rig(testing::FastRig3Scene(), Options(100.0, K));
  ASSERT_TRUE(rig.Configure().ok());
  EXPECT_EQ(rig.camera(1).num_preloaded(), K);
  // Reference hashes straight from the renderer.
  std::vector<uint64_t> expected;
  for (int k = 0; k < K; ++k) {
    const cv::Mat img = rig.renderer().Render(1, 10 + k).image;
    expected.push_back(testing::HashPixels(img.data, img.cols, img.rows, img.step));
  }
  ASSERT_NE(expected[0], expected[1]);  // the object moves between frames
  const auto rec = Stream(&rig, 200);
  ASSERT_GE(rec[1].size(), MinFrames(8));
  for (const auto& r : rec[1]) {
    EXPECT_EQ(r.meta.source_frame, 10 + static_cast<int64_t>(r.meta.sequence % K));
    EXPECT_EQ(r.image_hash, expected[r.meta.sequence % K]) << "sequence " << r.meta.sequence;
  }
}

// realtime_grid: triggers on the multiples of the period on CLOCK_REALTIME, sequence = that
// multiple, so processes that never talk (detection nodes, tests/lcm/replay_detections.py)
// agree on trigger times and scene frames.
TEST(CaptureSim, RealtimeGridTriggersOnTheRealtimeMultiplesOfThePeriod) {
  const int K = 3;
  SimRigOptions o = Options(100.0, K);
  o.realtime_grid = true;
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  const auto rec = Stream(&rig, 200);
  ASSERT_GE(rec[0].size(), MinFrames(5));
  timespec rt{}, mt{};
  clock_gettime(CLOCK_REALTIME, &rt);
  clock_gettime(CLOCK_MONOTONIC, &mt);
  const int64_t rt_minus_mono =
      (rt.tv_sec - mt.tv_sec) * 1'000'000'000LL + (rt.tv_nsec - mt.tv_nsec);
  const int64_t period = 10'000'000;
  for (const auto& r : rec[0]) {
    const int64_t t_rt = r.meta.trigger_ns + rt_minus_mono;
    // The same instant on both clocks, up to the offset's reading (and an NTP slew meanwhile).
    EXPECT_NEAR(static_cast<double>(t_rt - static_cast<int64_t>(r.meta.sequence) * period), 0.0,
                1e6)
        << r.meta.sequence;
    EXPECT_EQ(r.meta.source_frame, 10 + static_cast<int64_t>(r.meta.sequence % K));
  }
  EXPECT_GT(rec[0].front().meta.sequence, 1'000'000'000u);  // realtime / 10 ms, not from 0
}

// The bumped-camera hook (MCTRACKD_TEST_SIM_MOVE_CAMERA): from trigger n on camera 1 shows the
// scene from the moved pose, preloaded or rendered per frame; before it, and the other cameras
// always, the scene pose.
TEST(CaptureSim, MovedCameraShowsTheMovedPoseFromItsTrigger) {
  for (const int K : {3, 0}) {
    SimRigOptions o = Options(100.0, K);
    o.move_camera = 1;
    o.move_from_trigger = 5;
    o.move_mm = 10.0;
    o.move_deg = 1.0;
    SimRig rig(testing::FastRig3Scene(), o);
    ASSERT_TRUE(rig.Configure().ok());
    sim::Scene moved = rig.scene();
    moved.cameras[1].rig_from_camera =
        moved.cameras[1].rig_from_camera *
        Rigid3d(Eigen::Quaterniond(
                    Eigen::AngleAxisd(M_PI / 180.0, Eigen::Vector3d(1, 1, 0).normalized())),
                0.01 * Eigen::Vector3d(1, -1, 1).normalized());
    const sim::Renderer moved_renderer(moved);
    // 8 frames of camera 1 whatever the render speed (ASan: ~10x slower), so some come from
    // trigger 5 on: the test checks content, not rate.
    const auto rec = Stream(&rig, 300, 8);
    ASSERT_GE(rec[1].size(), MinFrames(8));
    int before = 0, after = 0;
    for (int k : {0, 1}) {
      for (const auto& r : rec[k]) {
        const int frame = static_cast<int>(r.meta.source_frame);
        const cv::Mat old_img = rig.renderer().Render(k, frame).image;
        const cv::Mat new_img = moved_renderer.Render(k, frame).image;
        const uint64_t old_hash =
            testing::HashPixels(old_img.data, old_img.cols, old_img.rows, old_img.step);
        const uint64_t new_hash =
            testing::HashPixels(new_img.data, new_img.cols, new_img.rows, new_img.step);
        const bool is_moved = k == 1 && r.meta.sequence >= 5;
        if (k == 1) {
          ASSERT_NE(old_hash, new_hash);  // the move shows in the image
        }
        EXPECT_EQ(r.image_hash, is_moved ? new_hash : old_hash)
            << "K " << K << " camera " << k << " sequence " << r.meta.sequence;
        if (k == 1) (is_moved ? after : before)++;
      }
    }
    EXPECT_GT(before, 0);
    EXPECT_GT(after, 0);
  }
  SimRigOptions bad = Options(100.0, 0);
  bad.move_camera = 7;
  EXPECT_FALSE(bad.Check(3));
}

TEST(CaptureSim, PerCameraDelayShowsInArrivalTimes) {
  SimRigOptions o = Options(40.0, 1);
  o.camera_delay_ns = {0, 15'000'000, 0};
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  const auto rec = Stream(&rig, 400);
  auto median_latency = [](const std::vector<RecordingConsumer::Record>& r) {
    std::vector<int64_t> d;
    for (const auto& x : r) d.push_back(x.meta.arrival_ns - x.meta.trigger_ns);
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  };
  ASSERT_GE(rec[1].size(), MinFrames(8));
  for (const auto& r : rec[1]) EXPECT_GE(r.meta.arrival_ns - r.meta.trigger_ns, 15'000'000);
  if (!mct::testing::UnderSanitizer()) {
    EXPECT_LT(median_latency(rec[0]), 10'000'000);
  }
  EXPECT_GE(median_latency(rec[1]), 15'000'000);
}

TEST(CaptureSim, CameraThatStopsDeliveringEntersTheErrorState) {
  // A 100 ms watchdog: under TSan the healthy cameras missed it too (real-time figure).
  if (mct::testing::UnderSanitizer()) GTEST_SKIP() << "100 ms watchdog, MCT_SANITIZER set";
  SimRigOptions o = Options(50.0, 1);
  o.stop_camera = 1;
  o.stop_after_frames = 4;
  o.stall_timeout_ns = 100'000'000;
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  RecordingConsumer c1(&rig.camera(1));  // blocks in Pop once camera 1 goes silent
  ASSERT_TRUE(rig.Start().ok());
  const auto t0 = std::chrono::steady_clock::now();
  while (rig.camera(1).state() != SourceState::kError &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(3))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(rig.camera(1).state(), SourceState::kError);
  EXPECT_NE(rig.camera(1).error_message().find("no frame"), std::string::npos);
  EXPECT_EQ(rig.camera(0).state(), SourceState::kStreaming);
  EXPECT_EQ(rig.camera(2).state(), SourceState::kStreaming);
  c1.Finish();  // returns: the error stopped camera 1's pool, waking the consumer
  EXPECT_EQ(c1.records().size(), 4u);
  EXPECT_EQ(rig.camera(1).counters().frames_captured, 4u);
  EXPECT_GT(rig.camera(0).counters().frames_captured, 5u);
  ASSERT_TRUE(rig.Stop().ok());
  for (int k = 0; k < 3; ++k) EXPECT_EQ(rig.camera(k).state(), SourceState::kConfigured);
}

// The periodic form (the soak's camera restarts): silent from trigger n + j * p until re-armed,
// on a fixed grid of trigger sequences that the restarts do not shift.
TEST(CaptureSim, PeriodicStopSilencesTheCameraOnTheTriggerGrid) {
  SimRigOptions o = Options(50.0, 1);
  o.stop_camera = 1;
  o.stop_after_frames = 4;
  o.stop_every_frames = 10;
  o.stall_timeout_ns = 100'000'000;
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  const auto wait_error = [&] {
    const auto t0 = std::chrono::steady_clock::now();
    while (rig.camera(1).state() != SourceState::kError &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(3))
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return rig.camera(1).state() == SourceState::kError;
  };
  std::vector<uint64_t> first, second;
  {
    RecordingConsumer c1(&rig.camera(1));
    ASSERT_TRUE(rig.Start().ok());
    ASSERT_TRUE(wait_error());
    c1.Finish();
    for (const auto& r : c1.records()) first.push_back(r.meta.sequence);
  }
  ASSERT_TRUE(rig.camera(1).Stop().ok());  // the daemon's re-arm
  ASSERT_TRUE(rig.camera(1).Start().ok());
  {
    RecordingConsumer c1(&rig.camera(1));
    ASSERT_TRUE(wait_error());
    c1.Finish();
    for (const auto& r : c1.records()) second.push_back(r.meta.sequence);
  }
  ASSERT_TRUE(rig.Stop().ok());
  EXPECT_EQ(first, (std::vector<uint64_t>{0, 1, 2, 3}));
  ASSERT_FALSE(second.empty());
  // Restarted after the block of trigger 4 began: delivers up to the next grid point, 14 + 10 j.
  EXPECT_GE(second.front(), 4u);
  EXPECT_EQ((second.back() + 1 - 4) % 10, 0u) << second.back();
  EXPECT_EQ((second.front() - 4) / 10, (second.back() - 4) / 10);  // one block, no longer
}

TEST(CaptureSim, StalledConsumerLosesOldFramesNotTriggers) {
  SimRigOptions o = Options(100.0, 1);
  o.pool.num_buffers = 3;
  o.pool.queue_capacity = 2;
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  ASSERT_TRUE(rig.Start().ok());  // nobody consumes
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  const uint64_t sent = rig.triggers_sent();
  ASSERT_TRUE(rig.Stop().ok());
  const SourceCounters c = rig.camera(0).counters();
  EXPECT_GE(sent, 15u);
  EXPECT_GE(c.frames_captured + c.trigger_overruns + 1, sent);
  EXPECT_EQ(c.pool.no_free_buffer, 0u);
  EXPECT_EQ(c.pool.dropped_oldest, c.pool.pushed - 2);  // the queue kept the newest two
}

// Free-running: each camera on its own grid, camera 1 8 ms after camera 0, camera 2 at
// +2000 ppm; each preloaded image shows the scene at its camera's own time.
TEST(CaptureSim, FreeRunningCamerasKeepTheirOffsetAndRate) {
  SimRigOptions o = Options(50.0, 0);
  o.trigger = SimTrigger::kFreerun;
  o.time_offset_ns = {0, 8'000'000, 0};
  o.rate_ppm = {0, 0, 2000};
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  // Stamps and content, not rate: enough frames however slowly this machine renders.
  const auto rec = Stream(&rig, 500, MinFrames(10));
  const double period = 20'000'000.0;
  for (int k = 0; k < 3; ++k) ASSERT_GE(rec[k].size(), MinFrames(10)) << "camera " << k;
  // Stamp of camera k's frame n: t0 + offset_k + n * period_k (t0 from camera 0's frames).
  const auto& f0 = rec[0].front().meta;
  const double t0 = f0.trigger_ns - f0.sequence * period;
  for (const auto& r : rec[1])
    EXPECT_NEAR(r.meta.trigger_ns - (t0 + 8e6 + r.meta.sequence * period), 0.0, 2.0);
  for (const auto& r : rec[2])
    EXPECT_NEAR(r.meta.trigger_ns - (t0 + r.meta.sequence * period / 1.002), 0.0, 2.0);
  // The image of camera 1 frame n is the scene 8 ms after grid time n.
  const auto& r1 = rec[1].back();
  const cv::Mat img =
      rig.renderer().Render(1, static_cast<int>(r1.meta.source_frame), 8'000'000).image;
  EXPECT_EQ(r1.image_hash, testing::HashPixels(img.data, img.cols, img.rows, img.step));
  // Offsets need freerun; a drifting camera cannot cycle preloaded frames.
  SimRigOptions bad = Options(50.0, 0);
  bad.time_offset_ns = {0, 1, 2};
  EXPECT_FALSE(SimRig(testing::FastRig3Scene(), bad).Configure().ok());
  bad.trigger = SimTrigger::kFreerun;
  bad.preload_frames = 2;
  bad.rate_ppm = {0, 10, 0};
  EXPECT_FALSE(SimRig(testing::FastRig3Scene(), bad).Configure().ok());
}

TEST(CaptureSim, RejectsBadOptions) {
  SimRigOptions o = Options(30.0, 1);
  o.camera_delay_ns = {1, 2};  // 3 cameras
  SimRig rig(testing::FastRig3Scene(), o);
  EXPECT_FALSE(rig.Configure().ok());
  EXPECT_FALSE(rig.Stop().ok());
}

}  // namespace
}  // namespace mct::capture
