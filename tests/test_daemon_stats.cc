// The daemon's latency statistics (daemon/latency_histogram.h, daemon/stats.h), and the
// auto-heal's worker (daemon/camera_healer.h) fed the way the tracker thread feeds it (here, so
// that the CI's TSan stage runs its hand-off between two threads).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "config/calibration_io.h"
#include "core/base/clock.h"
#include "core/base/content_id.h"
#include "core/base/input_file.h"
#include "daemon/camera_healer.h"
#include "daemon/detection_gate.h"
#include "daemon/latency_histogram.h"
#include "daemon/prediction_routes.h"
#include "daemon/publisher.h"
#include "daemon/service.h"
#include "daemon/stats.h"
#include "daemon/tracking_stage.h"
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
// Every LCM instance of the service is opened by OpenLcm: its error names the setting and the
// URL as configured (docs/lcm.md), what the journal shows for a bad lcm.* URL.
TEST(OpenLcm, OpensOrNamesTheSettingAndTheUrl) {
  auto ok = OpenLcm("lcm.url", "memq://", "for the test");
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_TRUE((*ok)->good());
  auto bad = OpenLcm("lcm.node_detections_url", "nosuch://x", "for node_clock_t");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().message,
            "lcm.node_detections_url: cannot open LCM at 'nosuch://x' for node_clock_t");
}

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
  // What `mctrack install-healed` checks against the installed calibration.
  EXPECT_NE(text->find(std::string(kHealedFromLine) + snap->calibration_id + "\n"),
            std::string::npos);
  EXPECT_NE(text->find(rig.calibration.cameras[k].camera.id + " moved "), std::string::npos);
}

// A reload that adds an object: the frame sets in flight were detected under the previous
// calibration (its predictions: the new object's markers not searched for, here one marker in
// one camera, as a background search's region finds it) and must not give the new object its
// first pose (one 4 cm marker seen by one camera: millimetres off in depth; cli.objects saw a
// 4.9 mm pose so). They stay on the previous tracker; the new one starts on the first set
// detected under the new calibration, with every marker, at the accuracy of a start.
TEST(TrackingStage, SetsDetectedBeforeAReloadStayOnThePreviousCalibration) {
  synth::TrackingSynthOptions so;
  so.num_objects = 2;
  const synth::TrackingRig rig = synth::MakeTrackingRig(so);
  const int n = static_cast<int>(rig.calibration.cameras.size());
  auto snapshot = [&](int objects, const char* id, uint64_t generation) {
    auto s = std::make_shared<RigSnapshot>();
    s->calibration = rig.calibration;
    s->calibration.objects.resize(objects);
    for (int c = 0; c < n; ++c) s->calibration_index.push_back(c);
    s->calibration_id = id;
    s->generation = generation;
    return std::shared_ptr<const RigSnapshot>(std::move(s));
  };
  const auto before = snapshot(1, "before", 1), after = snapshot(2, "after", 2);
  LcmOptions lcm;
  lcm.url = "memq://";
  auto publisher = Publisher::Create(lcm);
  ASSERT_TRUE(publisher.ok()) << publisher.error().message;
  BoundedQueue<CameraDetections> queue(64);
  PredictionBoard board(n);
  TrackingStageOptions ts;
  ts.assembler.num_cameras = n;
  const int64_t period_ns = 10'000'000;
  ts.assembler.frame_period_ns = period_ns;
  std::mutex mu;
  std::map<int64_t, Rigid3d> object1;  // frame set -> pose of the added object
  ts.test_on_pose = [&](const PoseRecord& r) {
    std::lock_guard<std::mutex> lock(mu);
    if (*r.object_id == "object1" && r.summary->has_pose)
      object1[r.frame_set_seq] = r.summary->rig_from_object;
  };
  auto stage = TrackingStage::Create(ts, before, &queue, publisher->get(), &board);
  ASSERT_TRUE(stage.ok()) << stage.error().message;
  (*stage)->Start();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.15);
  const int64_t start = MonotonicNowNs();
  constexpr int kReload = 20, kInFlight = 2, kSets = 40;
  auto truth = [&](int object, int f) { return synth::TruthPose(rig, object, f * 1e-2); };
  for (int f = 0; f < kSets; ++f) {
    if (f == kReload) {
      ASSERT_TRUE((*stage)->Replace(after).ok());
    }
    const bool old = f < kReload + kInFlight;
    synth::PerCamera dets = synth::Render(rig, {truth(0, f), truth(1, f)}, 0.0, &rng);
    if (f >= kReload && old) {  // object1 (ids 10-17) only where a region found it
      int cam = 0, id = -1;     // the first camera seeing object1, its first marker
      for (int c = 0; c < n && id < 0; ++c) {
        for (const MarkerObservation& o : dets[c]) {
          if (o.id >= 10 && id < 0) {
            cam = c;
            id = o.id;
          }
        }
      }
      ASSERT_GE(id, 10);
      const synth::PerCamera found = synth::Keep(dets, cam, id);
      for (int c = 0; c < n; ++c) {
        auto& v = dets[c];
        v.erase(std::remove_if(v.begin(), v.end(), [](const auto& o) { return o.id >= 10; }),
                v.end());
        v.insert(v.end(), found[c].begin(), found[c].end());
      }
    }
    const int64_t trigger = start + f * period_ns;
    for (int c = 0; c < n; ++c) {
      CameraDetections item;
      item.camera = c;
      item.sequence = f;
      item.trigger_ns = trigger;
      item.rig_generation = old ? before->generation : after->generation;
      item.markers = dets[c];
      for (MarkerObservation& o : item.markers)
        for (auto& uv : o.corners) uv += Eigen::Vector2d(noise(rng), noise(rng));
      queue.Push(std::move(item));
    }
    std::this_thread::sleep_until(
        std::chrono::steady_clock::time_point(std::chrono::nanoseconds(trigger + period_ns)));
  }
  for (int i = 0; i < 200 && (*stage)->counters().sets.load() < kSets; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  (*stage)->Stop();
  std::lock_guard<std::mutex> lock(mu);
  ASSERT_FALSE(object1.empty()) << "the added object was never tracked";
  const int64_t first = object1.begin()->first;
  const double first_mm =
      1e3 * (object1.begin()->second.translation - truth(1, first).translation).norm();
  double max_mm = 0.0;
  for (const auto& [f, pose] : object1)
    max_mm = std::max(max_mm, 1e3 * (pose.translation - truth(1, f).translation).norm());
  std::printf("object1: first pose at set %lld (reload at %d), %.3f mm; max %.3f mm over %zu\n",
              static_cast<long long>(first), kReload, first_mm, max_mm, object1.size());
  EXPECT_EQ(first, kReload + kInFlight) << "a set detected before the reload gave its pose";
  EXPECT_LT(max_mm, 0.5);
  EXPECT_EQ(object1.size(), static_cast<size_t>(kSets - kReload - kInFlight));
}

// role fuse: a received camera's prediction is for its detection node's next frame after now,
// on the set's trigger grid, also when the set comes late (it waited for a slow node, the
// tracker thread for a core). Before, it was for set + 1 period: a frame the node had detected
// long ago, beyond its max_late_periods, so its detection threads searched full frames. Local
// cameras' frames wait for their set: set + 1 period.
TEST(TrackingStage, ReceivedCamerasArePredictedForTheirNextFrameAfterNow) {
  const synth::TrackingRig rig = synth::MakeTrackingRig(synth::TrackingSynthOptions{});
  const int n = static_cast<int>(rig.calibration.cameras.size());
  auto s = std::make_shared<RigSnapshot>();
  s->calibration = rig.calibration;
  for (int c = 0; c < n; ++c) s->calibration_index.push_back(c);
  s->calibration_id = "cal";
  s->generation = 1;
  const std::shared_ptr<const RigSnapshot> snap = std::move(s);
  LcmOptions lcm;
  lcm.url = "memq://";
  auto publisher = Publisher::Create(lcm);
  ASSERT_TRUE(publisher.ok()) << publisher.error().message;
  const int64_t period_ns = 10'000'000;
  std::mt19937_64 rng(5);
  const synth::PerCamera dets = synth::Render(rig, {synth::TruthPose(rig, 0, 0.0)}, 0.0, &rng);
  for (const bool remote : {true, false}) {
    BoundedQueue<CameraDetections> queue(64);
    PredictionBoard board(n);
    TrackingStageOptions ts;
    ts.assembler.num_cameras = n;
    ts.assembler.frame_period_ns = period_ns;
    ts.first_remote_camera = remote ? 0 : -1;
    ts.node_id = "fusion";
    auto stage = TrackingStage::Create(ts, snap, &queue, publisher->get(), &board);
    ASSERT_TRUE(stage.ok()) << stage.error().message;
    (*stage)->Start();
    const int64_t pushed = MonotonicNowNs();
    const int64_t trigger = pushed - 30 * period_ns;  // the set comes 300 ms late
    for (int c = 0; c < n; ++c) {
      CameraDetections item;
      item.camera = c;
      item.sequence = 0;
      item.trigger_ns = trigger;
      item.rig_generation = snap->generation;
      item.markers = dets[c];
      queue.Push(std::move(item));
    }
    for (int i = 0; i < 200 && (*stage)->counters().sets.load() < 1; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    (*stage)->Stop();
    ASSERT_EQ((*stage)->counters().sets.load(), 1u);
    std::vector<PredictedQuad> quads;
    for (int c = 0; c < n; ++c) {
      const int64_t t = board.Read(c, snap->generation, &quads);
      if (remote) {
        EXPECT_GE(t, pushed) << "camera " << c << ": predicted for a frame already past";
        EXPECT_LT(t, MonotonicNowNs() + period_ns) << "camera " << c;
        EXPECT_EQ((t - trigger) % period_ns, 0) << "camera " << c << ": off the trigger grid";
      } else {
        EXPECT_EQ(t, trigger + period_ns) << "camera " << c;
      }
    }
  }
}

// lcm.predictions_per_node: a received camera's route is resolved when its node changes (a
// node heard after the start, a camera moved to another node) and not per frame set: no
// look-up of the node's id there (it locks the receiver and copies a string).
TEST(PredictionRoutes, ResolvedOnlyWhenACamerasNodeChanges) {
  struct Nodes : CameraNodes {
    std::vector<int> index{-1, -1};
    std::vector<std::string> ids{"det-a", "det-b"};
    mutable int id_calls = 0;
    int CameraNodeIndex(int r) const override { return index[r]; }
    std::string NodeId(int node) const override {
      ++id_calls;
      return ids[node];
    }
  } nodes;
  std::vector<std::string> resolved;
  PredictionRoutes routes(2, &nodes, [&](const std::string& id) {
    resolved.push_back(id);
    return id == "det-a" ? 7 : 9;
  });
  // No node heard yet: nobody to tell, nothing resolved.
  EXPECT_EQ(routes.Route(0), PredictionRoutes::kNoRoute);
  EXPECT_EQ(routes.Route(1), PredictionRoutes::kNoRoute);
  EXPECT_TRUE(resolved.empty());
  // det-a is heard for both cameras after the start: each resolved once, then cached.
  nodes.index = {0, 0};
  for (int set = 0; set < 100; ++set) {
    EXPECT_EQ(routes.Route(0), 7);
    EXPECT_EQ(routes.Route(1), 7);
  }
  EXPECT_EQ(resolved, (std::vector<std::string>{"det-a", "det-a"}));
  EXPECT_EQ(nodes.id_calls, 2);
  // Camera 1 moves to det-b (det-a restarted without it): resolved again, camera 0 untouched.
  nodes.index[1] = 1;
  EXPECT_EQ(routes.Route(1), 9);
  EXPECT_EQ(routes.Route(0), 7);
  EXPECT_EQ(resolved, (std::vector<std::string>{"det-a", "det-a", "det-b"}));
  EXPECT_EQ(nodes.id_calls, 3);
}

TEST(PredictionBoard, APredictionOfAnotherCalibrationIsNotRead) {
  PredictionBoard board(1);
  PredictedQuad q{};
  q.id = 3;
  for (auto& c : q.corners) c = Eigen::Vector2d::Zero();
  board.Write(0, {q}, 42, 1);
  std::vector<PredictedQuad> out;
  EXPECT_EQ(board.Read(0, 1, &out), 42);
  EXPECT_EQ(out.size(), 1u);
  EXPECT_EQ(board.Read(0, 2, &out), 0);
  EXPECT_TRUE(out.empty());
}

// After a reload that adds no marker (RegionsFromGeneration), the previous calibration's
// prediction is read, as regions only; a third calibration's is not.
TEST(PredictionBoard, ThePreviousCalibrationsPredictionPlacesRegionsOnly) {
  PredictionBoard board(1);
  PredictedQuad q{};
  q.id = 3;
  q.precise = true;
  for (auto& c : q.corners) c = Eigen::Vector2d(10, 20);
  board.Write(0, {q}, 42, 1);
  std::vector<PredictedQuad> out;
  bool carried = true;
  EXPECT_EQ(board.Read(0, 1, 0, &out, &carried), 42);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(carried);
  EXPECT_TRUE(out[0].precise);
  EXPECT_EQ(board.Read(0, 2, 1, &out, &carried), 42);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(carried);
  EXPECT_FALSE(out[0].precise);
  EXPECT_EQ(out[0].corners[2], Eigen::Vector2d(10, 20));
  EXPECT_EQ(board.Read(0, 3, 2, &out, &carried), 0);
  EXPECT_TRUE(out.empty());
  EXPECT_FALSE(carried);
  EXPECT_EQ(board.Read(0, 2, 0, &out, &carried), 0);
  EXPECT_TRUE(out.empty());
}

// The previous load's predictions place the regions unless the new one tracks a marker the old
// one did not (an added object: never predicted) or has other cameras.
TEST(RegionsFromGeneration, OnlyWhenNoMarkerIsAddedAndTheCamerasAreTheSame) {
  auto object = [](const std::string& id, std::vector<int> markers) {
    RigidObject o;
    o.id = id;
    for (int m : markers) o.markers.push_back({m, 0.04, Rigid3d()});
    return o;
  };
  RigSnapshot before;
  before.generation = 7;
  before.calibration_index = {0, 1};
  before.calibration.objects = {object("tool", {1, 2, 3})};
  RigSnapshot after = before;
  after.generation = 8;
  EXPECT_EQ(RegionsFromGeneration(before, after), 7u);  // a recalibration of the same object
  after.calibration.objects = {object("tool", {1, 3})};
  EXPECT_EQ(RegionsFromGeneration(before, after), 7u);  // a marker removed
  after.calibration.objects = {object("tool", {1, 2, 3}), object("probe", {9})};
  EXPECT_EQ(RegionsFromGeneration(before, after), 0u);  // an object added
  after.calibration.objects = {object("tool", {1, 2, 3, 4})};
  EXPECT_EQ(RegionsFromGeneration(before, after), 0u);  // a marker added
  after.calibration.objects = before.calibration.objects;
  after.calibration_index = {0};
  EXPECT_EQ(RegionsFromGeneration(before, after), 0u);
}

// A detection thread's snapshot: fetched (the owner's mutex) once per replacement, not per frame.
TEST(SnapshotCache, FetchesOnlyWhenTheVersionChanged) {
  auto a = std::make_shared<RigSnapshot>();
  a->generation = 1;
  auto b = std::make_shared<RigSnapshot>();
  b->generation = 2;
  std::shared_ptr<const RigSnapshot> current = a;
  uint64_t version = 0;
  int fetches = 0;
  SnapshotCache cache;
  auto get = [&] {
    return cache
        .Get([&] { return version; },
             [&] {
               ++fetches;
               return current;
             })
        ->generation;
  };
  for (int frame = 0; frame < 100; ++frame) EXPECT_EQ(get(), 1u);
  EXPECT_EQ(fetches, 1);
  current = b;  // Replace: the new snapshot, then the version
  ++version;
  for (int frame = 0; frame < 100; ++frame) EXPECT_EQ(get(), 2u);
  EXPECT_EQ(fetches, 2);
}

// Without a cap the gate only counts (no shared lock on every detection thread's path at each
// trigger); with one it still holds the detections beyond the cap back.
TEST(DetectionGate, CountsWithoutACapAndHoldsBackBeyondOne) {
  const std::atomic<bool> quit{false};
  std::atomic<int64_t> heartbeat{0};
  auto now = [] { return MonotonicNowNs(); };
  DetectionGate open(0);
  EXPECT_FALSE(open.locks());
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(open.Enter(quit, &heartbeat, now));
  EXPECT_EQ(open.max_active(), 3);
  for (int i = 0; i < 3; ++i) open.Leave();
  EXPECT_TRUE(open.Enter(quit, &heartbeat, now));
  EXPECT_EQ(open.max_active(), 3);
  open.Leave();

  DetectionGate capped(1);
  EXPECT_TRUE(capped.locks());
  ASSERT_TRUE(capped.Enter(quit, &heartbeat, now));
  std::atomic<bool> entered{false};
  std::thread second([&] {
    entered = capped.Enter(quit, &heartbeat, now);
    capped.Leave();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_FALSE(entered.load());  // held back while the slot is taken
  capped.Leave();
  second.join();
  EXPECT_TRUE(entered.load());
  EXPECT_EQ(capped.max_active(), 1);
}

}  // namespace
}  // namespace mct::daemon
