// Frame pool (drop policies, handle ownership, no allocation per frame, Stop) and the camera
// source lifecycle state machine (legal / illegal transitions, error state, watchdog).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <future>
#include <new>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "capture/source/camera_source.h"
#include "capture/source/frame_pool.h"
#include "capture/source/sim_source.h"
#include "tests/support/capture_util.h"
#include "tests/support/sanitizer.h"

// Counts every global allocation of this test executable (the no-allocation test reads it).
// GCC 12 flags free() in a replaced operator delete as mismatched once inlined; it is not.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<int64_t> g_allocations{0};
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace mct::capture {
namespace {

FrameMetadata Template(int w = 64, int h = 48) {
  FrameMetadata m;
  m.camera_id = "cam0";
  m.width = w;
  m.height = h;
  return m;
}

FramePoolOptions PoolOptions(int buffers, int queue, DropPolicy policy = DropPolicy::kDropOldest) {
  FramePoolOptions o;
  o.num_buffers = buffers;
  o.queue_capacity = queue;
  o.policy = policy;
  return o;
}

// Producer step: lease, stamp, queue. Returns false when the frame was dropped at Acquire.
bool Produce(FramePool* pool, uint64_t seq) {
  FrameHandle f = pool->Acquire();
  if (!f) return false;
  f.meta().sequence = seq;
  f.data()[0] = static_cast<uint8_t>(seq);
  pool->Push(std::move(f));
  return true;
}

TEST(CapturePool, HandlesReturnTheirBuffers) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(3, 2), Template()).ok());
  EXPECT_EQ(pool.free_buffers(), 3);
  {
    FrameHandle a = pool.Acquire(), b = pool.Acquire(), c = pool.Acquire();
    ASSERT_TRUE(a && b && c);
    EXPECT_EQ(pool.free_buffers(), 0);
    EXPECT_FALSE(pool.Acquire());  // all held outside the queue: the new frame is dropped
    EXPECT_EQ(pool.counters().no_free_buffer, 1u);
    FrameHandle moved = std::move(a);
    EXPECT_FALSE(a);  // NOLINT: moved-from is empty by contract
    EXPECT_EQ(pool.free_buffers(), 0);
    moved.Reset();
    EXPECT_EQ(pool.free_buffers(), 1);
    b = std::move(c);  // move-assign releases b's old buffer
    EXPECT_EQ(pool.free_buffers(), 2);
  }
  EXPECT_EQ(pool.free_buffers(), 3);
  // Allocate is refused while a handle is out.
  FrameHandle held = pool.Acquire();
  EXPECT_FALSE(pool.Allocate(PoolOptions(3, 2), Template()).ok());
  held.Reset();
  EXPECT_TRUE(pool.Allocate(PoolOptions(4, 2), Template()).ok());
  EXPECT_FALSE(pool.Allocate(PoolOptions(4, 5), Template()).ok());  // queue > buffers
}

TEST(CapturePool, StalledConsumerDropsOldestWithoutBlockingTheProducer) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(6, 3), Template(640, 480)).ok());
  // The consumer took two frames and stalls holding them.
  ASSERT_TRUE(Produce(&pool, 1000) && Produce(&pool, 1001));
  FrameHandle held1 = pool.Pop(), held2 = pool.Pop();
  ASSERT_TRUE(held1 && held2);
  const int n = 20000;
  std::vector<int64_t> push_ns;
  push_ns.reserve(n);
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(Produce(&pool, i));  // buffers are always reclaimable from the queue
    push_ns.push_back(
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0)
            .count());
  }
  // A producer that waited for the stalled consumer would hang; the timing bounds check that
  // the path stays O(1) (the max allows for preemption on a loaded host). Under a sanitizer
  // (slow code on a shared machine) the percentile is a real-time figure, not checked.
  std::sort(push_ns.begin(), push_ns.end());
  if (!mct::testing::UnderSanitizer()) {
    EXPECT_LT(push_ns[n * 999 / 1000], 200'000) << "99.9th percentile push time, ns";
  }
  EXPECT_LT(push_ns.back(), 100'000'000 * mct::testing::SanitizerTimeScale())
      << "max push time, ns";
  const PoolCounters c = pool.counters();
  EXPECT_EQ(c.pushed, static_cast<uint64_t>(n) + 2);
  EXPECT_EQ(c.no_free_buffer, 0u);
  EXPECT_EQ(c.dropped_oldest, static_cast<uint64_t>(n - 3));
  // The queue holds the newest frames, oldest first.
  for (int i = n - 3; i < n; ++i) {
    FrameHandle f = pool.TryPop();
    ASSERT_TRUE(f);
    EXPECT_EQ(f.meta().sequence, static_cast<uint64_t>(i));
    EXPECT_EQ(f.data()[0], static_cast<uint8_t>(i));
  }
  EXPECT_FALSE(pool.TryPop());
  EXPECT_EQ(held1.meta().sequence, 1000u);  // held frames were never touched
}

TEST(CapturePool, ConsumerHoldingEveryBufferMakesNewFramesDrop) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(2, 1), Template()).ok());
  ASSERT_TRUE(Produce(&pool, 0));
  FrameHandle a = pool.Pop();
  ASSERT_TRUE(Produce(&pool, 1));
  FrameHandle b = pool.Pop();
  EXPECT_FALSE(Produce(&pool, 2));
  EXPECT_FALSE(Produce(&pool, 3));
  EXPECT_EQ(pool.counters().no_free_buffer, 2u);
  a.Reset();
  EXPECT_TRUE(Produce(&pool, 4));
  EXPECT_EQ(pool.TryPop().meta().sequence, 4u);
}

TEST(CapturePool, NoAllocationAndStableBuffersAfterAllocate) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(5, 3), Template(640, 480)).ok());
  std::set<const uint8_t*> addresses;
  for (int i = 0; i < pool.num_buffers(); ++i) addresses.insert(pool.buffer_address(i));
  ASSERT_EQ(addresses.size(), 5u);
  std::vector<FrameHandle> held;
  held.reserve(8);
  {  // the counter is live (the replaced operator new is the one in use)
    const int64_t a = g_allocations.load();
    std::vector<char> v(
        std::strlen(::testing::UnitTest::GetInstance()->current_test_info()->name()) + 64, 'x');
    EXPECT_EQ(v[1], 'x');
    EXPECT_GT(g_allocations.load(), a);
  }
  bool all_known = true;
  const int64_t before = g_allocations.load();
  for (int i = 0; i < 5000; ++i) {
    Produce(&pool, i);
    if (i % 3 == 0) Produce(&pool, i);  // also exercises drop-oldest
    if (FrameHandle f = pool.TryPop()) {
      all_known = all_known && addresses.count(f.data()) == 1;
      if (i % 7 == 0 && held.size() < 2) held.push_back(std::move(f));  // consumer keeps some
    }
    if (i % 11 == 0) held.clear();
  }
  EXPECT_EQ(g_allocations.load(), before) << "the frame path allocated";
  EXPECT_TRUE(all_known) << "a frame used a buffer outside the pool";
  for (int i = 0; i < pool.num_buffers(); ++i) EXPECT_TRUE(addresses.count(pool.buffer_address(i)));
  const PoolCounters c = pool.counters();
  EXPECT_GT(c.dropped_oldest, 0u);
  EXPECT_EQ(c.pushed, c.delivered + c.dropped_oldest + pool.queued());
}

TEST(CapturePool, StopWakesABlockedConsumerAndDrainsFirst) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(4, 2), Template()).ok());
  std::promise<void> entered;
  auto consumer = std::async(std::launch::async, [&] {
    entered.set_value();
    return static_cast<bool>(pool.Pop());
  });
  entered.get_future().wait();
  EXPECT_EQ(consumer.wait_for(std::chrono::milliseconds(50)), std::future_status::timeout);
  pool.Stop();
  ASSERT_EQ(consumer.wait_for(std::chrono::seconds(2)), std::future_status::ready);
  EXPECT_FALSE(consumer.get());
  // After Restart, frames queued before Stop are still drained, then Pop returns at once.
  pool.Restart();
  ASSERT_TRUE(Produce(&pool, 7) && Produce(&pool, 8));
  pool.Stop();
  EXPECT_FALSE(pool.Acquire());
  EXPECT_EQ(pool.Pop().meta().sequence, 7u);
  EXPECT_EQ(pool.Pop().meta().sequence, 8u);
  EXPECT_FALSE(pool.Pop());
  EXPECT_FALSE(pool.PopFor(1'000'000'000));
}

TEST(CapturePool, BlockProducerPolicyNeverDrops) {
  FramePool pool;
  ASSERT_TRUE(pool.Allocate(PoolOptions(2, 1, DropPolicy::kBlockProducer), Template()).ok());
  const int n = 200;
  auto producer = std::async(std::launch::async, [&] {
    for (int i = 0; i < n; ++i)
      if (!Produce(&pool, i)) return i;
    return n;
  });
  for (int i = 0; i < n; ++i) {
    FrameHandle f = pool.PopFor(2'000'000'000);
    ASSERT_TRUE(f);
    EXPECT_EQ(f.meta().sequence, static_cast<uint64_t>(i));
    if (i % 50 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));  // slow consumer
  }
  EXPECT_EQ(producer.get(), n);
  EXPECT_EQ(pool.counters().dropped_oldest, 0u);
  EXPECT_EQ(pool.counters().no_free_buffer, 0u);
  // A producer blocked on a full pool is woken by Stop.
  FrameHandle a = pool.Acquire(), b = pool.Acquire();
  auto blocked = std::async(std::launch::async, [&] { return static_cast<bool>(pool.Acquire()); });
  EXPECT_EQ(blocked.wait_for(std::chrono::milliseconds(50)), std::future_status::timeout);
  pool.Stop();
  ASSERT_EQ(blocked.wait_for(std::chrono::seconds(2)), std::future_status::ready);
  EXPECT_FALSE(blocked.get());
}

// The whole streaming path of a preloaded sim rig (trigger, capture thread, copy into the
// pool, queue, consumer pop/release) allocates nothing once started.
TEST(CapturePool, PreloadedSimRigStreamsWithoutAllocating) {
  SimRigOptions o;
  o.fps = 100.0;
  o.preload_frames = 2;
  SimRig rig(testing::FastRig3Scene(), o);
  ASSERT_TRUE(rig.Configure().ok());
  std::atomic<int> frames{0};
  std::vector<std::thread> consumers;
  for (int k = 0; k < rig.num_cameras(); ++k)
    consumers.emplace_back([&, k] {
      while (FrameHandle f = rig.camera(k).frames().Pop()) frames.fetch_add(1);
    });
  ASSERT_TRUE(rig.Start().ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // threads up and running
  const int64_t allocs0 = g_allocations.load();
  const int frames0 = frames.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int64_t allocs = g_allocations.load() - allocs0;
  const int streamed = frames.load() - frames0;
  ASSERT_TRUE(rig.Stop().ok());
  for (auto& t : consumers) t.join();
  EXPECT_GE(streamed, 30);
  EXPECT_EQ(allocs, 0) << "allocations while streaming " << streamed << " frames";
}

// ---------------------------------------------------------------------------------------------
// A backend without a device: a producer thread delivering frames until stopped; OnStop can be
// held to observe the `stopping` state; OnStart can be made to fail.
class FakeSource final : public CameraSource {
 public:
  ~FakeSource() override { Shutdown(); }
  void Fault(const std::string& why) { ReportError(why); }
  bool fail_start = false;
  int start_ms = 0;     // OnStart takes this long (a camera being opened)
  bool silent = false;  // the producer delivers nothing
  std::promise<void> stop_entered;
  std::shared_future<void> release_stop;

 protected:
  Status OnConfigure(const SourceConfig&) override { return OkStatus(); }
  Status OnStart() override {
    if (fail_start) return MakeError("fake: device busy");
    std::this_thread::sleep_for(std::chrono::milliseconds(start_ms));
    quit_ = false;
    thread_ = std::thread([this] {
      for (uint64_t seq = 0; !quit_; ++seq) {
        if (FrameHandle f = silent ? FrameHandle() : pool_.Acquire()) {
          f.meta().sequence = seq;
          f.meta().trigger_ns = MonotonicNowNs();
          Deliver(std::move(f));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
    return OkStatus();
  }
  void OnStop() override {
    if (release_stop.valid()) {
      stop_entered.set_value();
      release_stop.wait();
    }
    quit_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::atomic<bool> quit_{false};
  std::thread thread_;
};

SourceConfig FakeConfig() {
  SourceConfig c;
  c.camera_id = "cam0";
  c.width = 32;
  c.height = 24;
  c.pool = PoolOptions(4, 2);
  c.stall_timeout_ns = 100'000'000;
  return c;
}

// The watchdog counts from the end of OnStart: a backend that took longer than the stall
// timeout to open its camera is not in error before its first frame could come.
TEST(CaptureSource, StallTimeoutCountsFromTheBackendsStart) {
  FakeSource s;
  s.start_ms = 200;  // stall timeout 100 ms
  s.silent = true;
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  ASSERT_TRUE(s.Start().ok());
  EXPECT_FALSE(s.CheckStall(MonotonicNowNs()));
  EXPECT_EQ(s.state(), SourceState::kStreaming);
  EXPECT_TRUE(s.CheckStall(MonotonicNowNs() + 150'000'000));
}

TEST(CaptureSource, LegalTransitions) {
  FakeSource s;
  EXPECT_EQ(s.state(), SourceState::kClosed);
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  EXPECT_EQ(s.state(), SourceState::kConfigured);
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());  // reconfigure
  ASSERT_TRUE(s.Start().ok());
  EXPECT_EQ(s.state(), SourceState::kStreaming);
  FrameHandle f = s.frames().PopFor(1'000'000'000);
  ASSERT_TRUE(f);
  EXPECT_EQ(f.meta().camera_id, "cam0");
  EXPECT_EQ(f.meta().width, 32);
  EXPECT_EQ(f.meta().stride, 32);
  EXPECT_GE(f.meta().arrival_ns, f.meta().trigger_ns);
  f.Reset();
  ASSERT_TRUE(s.Stop().ok());
  EXPECT_EQ(s.state(), SourceState::kConfigured);
  ASSERT_TRUE(s.Start().ok());  // restart after stop
  ASSERT_TRUE(s.Close().ok());  // streaming -> stopping -> closed
  EXPECT_EQ(s.state(), SourceState::kClosed);
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  ASSERT_TRUE(s.Close().ok());
  EXPECT_EQ(s.state(), SourceState::kClosed);
}

TEST(CaptureSource, IllegalTransitionsReturnErrorsAndKeepTheState) {
  FakeSource s;
  EXPECT_FALSE(s.Start().ok());
  EXPECT_FALSE(s.Stop().ok());
  EXPECT_FALSE(s.Close().ok());
  EXPECT_EQ(s.state(), SourceState::kClosed);
  SourceConfig bad = FakeConfig();
  bad.width = 0;
  EXPECT_FALSE(s.Configure(bad).ok());
  EXPECT_EQ(s.state(), SourceState::kClosed);
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  EXPECT_FALSE(s.Stop().ok());
  EXPECT_EQ(s.state(), SourceState::kConfigured);
  ASSERT_TRUE(s.Start().ok());
  const Status again = s.Start();
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.error().message.find("streaming"), std::string::npos);
  EXPECT_FALSE(s.Configure(FakeConfig()).ok());
  EXPECT_EQ(s.state(), SourceState::kStreaming);
  // Reconfiguring while the consumer holds a frame is refused.
  FrameHandle held = s.frames().PopFor(1'000'000'000);
  ASSERT_TRUE(held);
  ASSERT_TRUE(s.Stop().ok());
  EXPECT_FALSE(s.Configure(FakeConfig()).ok());
  held.Reset();
  EXPECT_TRUE(s.Configure(FakeConfig()).ok());
  // A failing backend start leaves the source configured.
  s.fail_start = true;
  EXPECT_FALSE(s.Start().ok());
  EXPECT_EQ(s.state(), SourceState::kConfigured);
}

TEST(CaptureSource, StoppingIsObservableWhileTheBackendStops) {
  FakeSource s;
  std::promise<void> release;
  s.release_stop = release.get_future().share();
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  ASSERT_TRUE(s.Start().ok());
  auto stopper = std::async(std::launch::async, [&] { return s.Stop().ok(); });
  s.stop_entered.get_future().wait();
  EXPECT_EQ(s.state(), SourceState::kStopping);
  EXPECT_TRUE(s.frames().stopped());
  release.set_value();
  EXPECT_TRUE(stopper.get());
  EXPECT_EQ(s.state(), SourceState::kConfigured);
}

TEST(CaptureSource, FaultAndWatchdogEnterErrorAndWakeTheConsumer) {
  FakeSource s;
  ASSERT_TRUE(s.Configure(FakeConfig()).ok());
  ASSERT_TRUE(s.Start().ok());
  EXPECT_FALSE(s.CheckStall(MonotonicNowNs()));  // frames are flowing
  // Drain, then block a consumer until the fault.
  auto consumer = std::async(std::launch::async, [&] {
    int n = 0;
    while (s.frames().Pop()) ++n;
    return n;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  s.Fault("link down");
  EXPECT_EQ(s.state(), SourceState::kError);
  ASSERT_EQ(consumer.wait_for(std::chrono::seconds(2)), std::future_status::ready);
  EXPECT_GT(consumer.get(), 0);
  EXPECT_NE(s.error_message().find("link down"), std::string::npos);
  EXPECT_FALSE(s.Start().ok());
  EXPECT_FALSE(s.Configure(FakeConfig()).ok());
  ASSERT_TRUE(s.Stop().ok());  // error -> stopping -> configured
  EXPECT_EQ(s.state(), SourceState::kConfigured);
  // Watchdog with an explicit clock: silent for longer than stall_timeout_ns -> error.
  ASSERT_TRUE(s.Start().ok());
  EXPECT_TRUE(s.error_message().empty());
  EXPECT_FALSE(s.CheckStall(MonotonicNowNs() + 50'000'000));
  EXPECT_TRUE(s.CheckStall(MonotonicNowNs() + 10'000'000'000));
  EXPECT_EQ(s.state(), SourceState::kError);
  EXPECT_NE(s.error_message().find("no frame"), std::string::npos);
  ASSERT_TRUE(s.Close().ok());  // error -> closed
  EXPECT_EQ(s.state(), SourceState::kClosed);
}

}  // namespace
}  // namespace mct::capture
