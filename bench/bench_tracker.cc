// Tracker solve time per frame set: 5 cameras (0.9 m circle, 640x480 radtan) x 8 visible 4 cm
// markers (160 corners), warm start along a smooth trajectory and cold start from IPPE.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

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
  double iterations = 0, poses = 0, cold_starts = 0;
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
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["detections"] = seq.detections;
  state.counters["lm_steps"] = iterations / n;
  state.counters["pose_rate"] = poses / n;
  state.counters["cold_rate"] = cold_starts / n;
}

void BM_TrackWarm_5cams_8markers(benchmark::State& state) { Run(state, true, false); }
void BM_TrackCold_5cams_8markers(benchmark::State& state) { Run(state, true, true); }
void BM_TrackWarm_5cams_faces(benchmark::State& state) { Run(state, false, false); }
void BM_TrackCold_5cams_faces(benchmark::State& state) { Run(state, false, true); }

BENCHMARK(BM_TrackWarm_5cams_8markers)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackCold_5cams_8markers)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackWarm_5cams_faces)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackCold_5cams_faces)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
