// Tracker solve time per frame set: 5 cameras (0.9 m circle, 640x480 radtan) x 8 visible 4 cm
// markers (160 corners), warm start along a smooth trajectory and cold start from IPPE; and the
// parts of a warm solve on one frame set (Jacobian pass, cost-only pass, chord pass, covariance,
// one LM solve). Counters: LM steps, Jacobian / chord passes per call.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/tracking/multi_tracker.h"
#include "core/tracking/pose_solver.h"
#include "core/tracking/tracker.h"
// The synthetic generator shared with tests/test_tracking*.cc (no gtest dependency); included
// as source because benchmarks do not link the test-support library.
#include "tests/support/tracking_synth.cc"  // NOLINT(build/include)

namespace {

using mct::synth::PerCamera;
constexpr int64_t kFrameNs = 16'666'667;  // 60 Hz

struct Sequence {
  mct::synth::TrackingRig rig;
  std::vector<PerCamera> frames;  // ping-pong along the trajectory, so it can loop warm
  int detections = 0;
};

Sequence MakeSequence(bool top_grid) {
  mct::synth::TrackingSynthOptions o;
  o.top_grid = top_grid;
  o.height = top_grid ? 0.6 : 0.3;
  Sequence s{mct::synth::MakeTrackingRig(o), {}, 0};
  std::mt19937_64 rng(1);
  const int n = 120;
  for (int i = 0; i < 2 * n; ++i) {
    const int f = i < n ? i : 2 * n - 1 - i;
    const mct::Rigid3d pose = mct::synth::TruthPose(s.rig, 0, f * kFrameNs * 1e-9);
    s.frames.push_back(mct::synth::Render(s.rig, {pose}, 0.3, &rng));
    s.detections += mct::synth::CountDetections(s.frames.back());
  }
  s.detections /= static_cast<int>(s.frames.size());
  return s;
}

void Run(benchmark::State& state, bool top_grid, bool cold) {
  const Sequence seq = MakeSequence(top_grid);
  mct::ObjectTracker tracker(seq.rig.calibration, 0, {});
  int64_t t = 0;
  size_t i = 0;
  double iterations = 0, poses = 0, cold_starts = 0, jacobian_passes = 0, chord_passes = 0;
  // Prime the warm path with one cold start outside the timing.
  tracker.Track(seq.frames[0], t);
  for (auto _ : state) {
    if (cold) tracker.Reset();
    t += kFrameNs;
    i = (i + 1) % seq.frames.size();
    const mct::TrackSummary s = tracker.Track(seq.frames[i], t);
    benchmark::DoNotOptimize(s);
    iterations += s.iterations;
    poses += s.has_pose;
    cold_starts += s.cold_start;
    jacobian_passes += s.jacobian_passes;
    chord_passes += s.chord_passes;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["detections"] = seq.detections;
  state.counters["lm_steps"] = iterations / n;
  state.counters["pose_rate"] = poses / n;
  state.counters["cold_rate"] = cold_starts / n;
  state.counters["jac_passes"] = jacobian_passes / n;
  state.counters["chord_passes"] = chord_passes / n;
}

// The daemon's tracker (MultiObjectTracker, one object) with the bumped-camera detector on
// (state.range(1) = 1) or off: its cost per frame set (leave-one-out residuals, CUSUM).
void BM_MultiWarm(benchmark::State& state) {
  const Sequence seq = MakeSequence(state.range(0) != 0);
  mct::TrackerOptions options;
  options.bump_detector.enabled = state.range(1) != 0;
  auto tracker = mct::MultiObjectTracker::Create(seq.rig.calibration, options);
  std::vector<mct::TrackSummary> out;
  int64_t t = 0;
  size_t i = 0;
  tracker->Track(seq.frames[0], t, &out);
  for (auto _ : state) {
    t += kFrameNs;
    i = (i + 1) % seq.frames.size();
    tracker->Track(seq.frames[i], t, &out);
    benchmark::DoNotOptimize(out);
  }
  state.counters["detections"] = seq.detections;
}
BENCHMARK(BM_MultiWarm)
    ->ArgNames({"top_grid", "bump"})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({0, 0})
    ->Args({0, 1})
    ->Unit(benchmark::kMicrosecond);

void BM_TrackWarm_5cams_8markers(benchmark::State& state) { Run(state, true, false); }
void BM_TrackCold_5cams_8markers(benchmark::State& state) { Run(state, true, true); }
void BM_TrackWarm_5cams_faces(benchmark::State& state) { Run(state, false, false); }
void BM_TrackCold_5cams_faces(benchmark::State& state) { Run(state, false, true); }

// Parts of one warm solve, on one frame set of the 8-marker sequence.
struct Parts {
  Sequence seq = MakeSequence(true);
  std::vector<mct::TrackerCamera> cameras;
  std::vector<mct::PoseCorner> corners;
  mct::Rigid3d pose;
  Parts() {
    for (const auto& c : seq.rig.calibration.cameras) {
      const mct::Rigid3d cfr = c.rig_from_camera.Inverse();
      cameras.push_back({c.camera, cfr.rotation.toRotationMatrix(), cfr.translation});
    }
    const auto& frame = seq.frames[10];
    int d = 0;
    for (size_t c = 0; c < frame.size(); ++c)
      for (const auto& obs : frame[c]) {
        const auto local = mct::MarkerCorners(0.04);
        for (int l = 0; l < 4; ++l)
          corners.push_back(
              {seq.rig.calibration.objects[0].Find(obs.id)->object_from_marker * local[l],
               obs.corners[l], static_cast<int>(c), d});
        ++d;
      }
    pose = mct::synth::TruthPose(seq.rig, 0, 10 * kFrameNs * 1e-9);
  }
};
// range(0): 1 = residuals + Jacobian, 0 = residuals only.
void BM_PartEvaluate(benchmark::State& state) {
  Parts p;
  mct::PoseEvaluation e;
  const bool jacobian = state.range(0) != 0;
  for (auto _ : state) {
    mct::EvaluatePose(p.cameras, p.corners, {}, p.pose, {}, jacobian, &e);
    benchmark::DoNotOptimize(e);
  }
  state.counters["corners"] = p.corners.size();
}
void BM_PartEvaluateChord(benchmark::State& state) {
  Parts p;
  mct::PoseEvaluation e;
  std::vector<double> D(6 * p.corners.size()), sq(p.corners.size() / 4);
  mct::EvaluatePose(p.cameras, p.corners, {}, p.pose, {}, true, &e, {nullptr, D.data()});
  for (auto _ : state) {
    mct::EvaluatePoseChord(p.cameras, p.corners, {}, p.pose, {}, &e,
                           {sq.data(), nullptr, D.data()});
    benchmark::DoNotOptimize(e);
  }
}
void BM_PartCovariance(benchmark::State& state) {
  Parts p;
  mct::PoseEvaluation e;
  mct::EvaluatePose(p.cameras, p.corners, {}, p.pose, {}, true, &e);
  for (auto _ : state) {
    auto c = mct::PoseCovariance(e.H, e.cost, static_cast<int>(p.corners.size()));
    benchmark::DoNotOptimize(c);
  }
}
void BM_PartSolve(benchmark::State& state) {
  Parts p;
  mct::PoseSolveSummary s;
  mct::PoseWorkspace ws;
  ws.Resize(p.corners.size(), p.corners.size() / 4);
  for (auto _ : state) {
    mct::Rigid3d x = p.pose;
    mct::SolvePose(p.cameras, p.corners, {}, {}, &x, &s, &ws);
    benchmark::DoNotOptimize(x);
  }
  state.counters["lm_steps"] = s.iterations;
  state.counters["jac"] = s.jacobian_passes;
  state.counters["chord"] = s.chord_passes;
}
BENCHMARK(BM_PartEvaluate)->Arg(1)->Arg(0);
BENCHMARK(BM_PartEvaluateChord);
BENCHMARK(BM_PartCovariance);
BENCHMARK(BM_PartSolve);

BENCHMARK(BM_TrackWarm_5cams_8markers)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackCold_5cams_8markers)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackWarm_5cams_faces)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackCold_5cams_faces)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
