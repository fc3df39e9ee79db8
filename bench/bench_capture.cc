// Capture pipeline costs: frame pool Acquire+Push+Pop+release (one thread, and producer /
// consumer threads), and the sim rig streaming 5 x 640x480 at 60 Hz from preloaded frames
// (process CPU time per second of streaming, from getrusage, consumers only pop and release).
#include <sys/resource.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>

#include "capture/sim/scene.h"
#include "capture/source/frame_pool.h"
#include "capture/source/sim_source.h"

namespace mct::capture {
namespace {

FramePoolOptions PoolOptions() {
  FramePoolOptions o;
  o.num_buffers = 8;
  o.queue_capacity = 4;
  return o;
}

FrameMetadata Vga() {
  FrameMetadata m;
  m.camera_id = "cam0";
  m.width = 640;
  m.height = 480;
  return m;
}

void BM_PoolPushPop(benchmark::State& state) {
  FramePool pool;
  if (!pool.Allocate(PoolOptions(), Vga()).ok()) state.SkipWithError("allocate");
  uint64_t seq = 0;
  for (auto _ : state) {
    FrameHandle f = pool.Acquire();
    f.meta().sequence = seq++;
    pool.Push(std::move(f));
    FrameHandle g = pool.TryPop();
    benchmark::DoNotOptimize(g.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PoolPushPop);

// Producer thread pushing as fast as it can, consumer popping: cost per delivered frame.
void BM_PoolTwoThreads(benchmark::State& state) {
  FramePool pool;
  if (!pool.Allocate(PoolOptions(), Vga()).ok()) state.SkipWithError("allocate");
  std::atomic<bool> quit{false};
  std::thread producer([&] {
    for (uint64_t seq = 0; !quit.load(std::memory_order_relaxed); ++seq)
      if (FrameHandle f = pool.Acquire()) {
        f.meta().sequence = seq;
        pool.Push(std::move(f));
      }
  });
  for (auto _ : state) {
    FrameHandle g = pool.Pop();
    benchmark::DoNotOptimize(g.data());
  }
  quit = true;
  pool.Stop();
  producer.join();
  const PoolCounters c = pool.counters();
  state.SetItemsProcessed(state.iterations());
  state.counters["dropped_oldest_frac"] =
      static_cast<double>(c.dropped_oldest) / static_cast<double>(c.pushed);
}
BENCHMARK(BM_PoolTwoThreads)->UseRealTime();

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void BM_SimRig5xVga60Hz(benchmark::State& state) {
  auto scene = sim::MakePreset("paper-r0.9", 1);
  if (!scene.ok()) return state.SkipWithError("preset");
  scene->render.supersample = 1;  // only preload cost; the streaming path never renders
  SimRigOptions o;
  o.fps = 60.0;
  o.preload_frames = 4;
  o.pool = PoolOptions();
  SimRig rig(std::move(scene.value()), o);
  if (!rig.Configure().ok()) return state.SkipWithError("configure");
  const double seconds = 2.0;
  for (auto _ : state) {
    std::atomic<uint64_t> delivered{0};
    std::vector<std::thread> consumers;
    for (int k = 0; k < rig.num_cameras(); ++k)
      consumers.emplace_back([&, k] {
        while (FrameHandle f = rig.camera(k).frames().Pop()) delivered.fetch_add(1);
      });
    const double cpu0 = CpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    if (!rig.Start().ok()) return state.SkipWithError("start");
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    (void)rig.Stop();
    for (auto& t : consumers) t.join();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = CpuSeconds() - cpu0;
    uint64_t dropped = 0, no_free = 0;
    for (int k = 0; k < rig.num_cameras(); ++k) {
      dropped += rig.camera(k).counters().pool.dropped_oldest;
      no_free += rig.camera(k).counters().pool.no_free_buffer;
    }
    state.counters["cpu_ms_per_s"] = 1e3 * cpu / wall;
    state.counters["frames_per_s"] = static_cast<double>(delivered.load()) / wall;
    state.counters["dropped_oldest"] = static_cast<double>(dropped);
    state.counters["no_free_buffer"] = static_cast<double>(no_free);
    state.counters["triggers_skipped"] = static_cast<double>(rig.triggers_skipped());
  }
}
BENCHMARK(BM_SimRig5xVga60Hz)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace mct::capture

BENCHMARK_MAIN();
