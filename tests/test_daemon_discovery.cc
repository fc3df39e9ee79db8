// mctrackd's background full-frame search (daemon/discovery.h): a submitted image's markers
// come back to the submitting camera only, a second request while one is outstanding is
// dropped and counted, the slot is free again once the result is taken, Stop() returns with a
// request pending. The service's worker thread under it (daemon/periodic_worker.h): runs when
// woken, at its start and every period when it has one, and Stop finishes a run under way, then
// drops a pending wake-up.
#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "core/markers/dictionary.h"
#include "daemon/discovery.h"
#include "daemon/periodic_worker.h"
#include "tests/support/markers_synth.h"

namespace mct::daemon {
namespace {

// OpenCV on the calling thread, as in mctrackd (daemon/main.cc). With OpenCV's TBB pool, TSan
// reported every image read on a TBB worker as a race with the discovery thread that wrote it:
// the hand-off is made of TBB's uninstrumented atomics, and the daemon never runs that way.
[[maybe_unused]] const bool kOpenCvOnCallingThread = (cv::setNumThreads(1), true);

cv::Mat Image(const std::vector<std::pair<int, Eigen::Vector2d>>& markers) {
  test::SynthOptions so;
  so.width = 320;
  so.height = 240;
  std::vector<test::SynthMarker> m;
  for (const auto& [id, tl] : markers) {
    test::SynthMarker s;
    s.id = id;
    const double side = 30.0;
    s.corners = {tl, tl + Eigen::Vector2d(side, 0), tl + Eigen::Vector2d(side, side),
                 tl + Eigen::Vector2d(0, side)};
    m.push_back(s);
  }
  return test::RenderSynthMarkers(*DictionaryIdFromName("DICT_4X4_50"), m, so, 1);
}

bool WaitResult(Discovery* d, int camera, std::vector<MarkerObservation>* out, int64_t* t) {
  for (int i = 0; i < 500; ++i) {
    if (d->TakeResult(camera, out, t)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

std::vector<int> Ids(const std::vector<MarkerObservation>& v) {
  std::vector<int> ids;
  for (const auto& o : v) ids.push_back(o.id);
  return ids;
}

TEST(Discovery, ReturnsEachCamerasMarkersAndDropsWhileBusy) {
  const cv::Mat a = Image({{3, {30, 30}}, {7, {200, 150}}});
  const cv::Mat b = Image({{21, {100, 60}}});
  auto d = Discovery::Create(MarkerDetectorOptions{}, {a.size(), b.size()});
  ASSERT_TRUE(d.ok()) << d.error().message;
  Discovery& disc = **d;
  std::vector<MarkerObservation> out;
  int64_t t = 0;
  EXPECT_FALSE(disc.TakeResult(0, &out, &t));  // nothing submitted
  // Not started yet: the request stays pending, so a second one is dropped.
  ASSERT_TRUE(disc.Submit(0, a, nullptr, 1000));
  EXPECT_FALSE(disc.Submit(0, b, nullptr, 2000));
  EXPECT_EQ(disc.dropped(0), 1u);
  ASSERT_TRUE(disc.Submit(1, b, nullptr, 3000));  // camera 1's own slot
  disc.Start();
  ASSERT_TRUE(WaitResult(&disc, 0, &out, &t));
  EXPECT_EQ(t, 1000);
  EXPECT_EQ(Ids(out), (std::vector<int>{3, 7}));  // image a, not the dropped b
  ASSERT_TRUE(WaitResult(&disc, 1, &out, &t));
  EXPECT_EQ(t, 3000);
  EXPECT_EQ(Ids(out), (std::vector<int>{21}));
  EXPECT_FALSE(disc.TakeResult(0, &out, &t));  // taken once
  // The slot is free again; the copy was taken at Submit, so changing the source is harmless.
  cv::Mat c = a.clone();
  ASSERT_TRUE(disc.Submit(0, c, nullptr, 4000));
  c.setTo(cv::Scalar(120));
  ASSERT_TRUE(WaitResult(&disc, 0, &out, &t));
  EXPECT_EQ(Ids(out), (std::vector<int>{3, 7}));
  EXPECT_EQ(disc.searches(), 3u);
  EXPECT_EQ(disc.dropped(1), 0u);
  disc.Stop();
}

TEST(Discovery, StopsWithARequestPending) {
  const cv::Mat a = Image({{3, {30, 30}}});
  auto d = Discovery::Create(MarkerDetectorOptions{}, {a.size()});
  ASSERT_TRUE(d.ok());
  ASSERT_TRUE((*d)->Submit(0, a, nullptr, 1));
  const auto t0 = std::chrono::steady_clock::now();
  (*d)->Stop();  // never started
  (*d)->Start();
  (*d)->Stop();  // started: either searched it or quit first; must return promptly
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
}

// Polls `done` for up to 5 s (a loaded CI host): false if it never became true.
template <typename F>
bool WaitFor(F done) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

TEST(PeriodicWorker, RunsOnlyWhenWokenWithoutAPeriod) {
  PeriodicWorker w;
  w.Stop();  // never started: nothing
  std::atomic<int> runs{0};
  w.Start("test-worker", 0, [&] { ++runs; });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(runs.load(), 0);  // no period: not at the start
  w.Wake();
  ASSERT_TRUE(WaitFor([&] { return runs.load() == 1; }));
  w.Wake();
  ASSERT_TRUE(WaitFor([&] { return runs.load() == 2; }));
  w.Stop();
  w.Stop();
  w.Wake();  // after Stop: no thread runs it
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(runs.load(), 2);
}

TEST(PeriodicWorker, RunsAtStartEveryPeriodAndWhenWoken) {
  std::atomic<int> runs{0}, at_start{0};
  {
    PeriodicWorker w;
    w.Start(
        "test-worker", 20'000'000, [&] { ++runs; }, [&] { at_start += runs.load() + 1; });
    ASSERT_TRUE(WaitFor([&] { return runs.load() >= 4; }));  // at the start, then every 20 ms
  }                                                          // the destructor stops it
  EXPECT_EQ(at_start.load(), 1);                             // once, before the first run
  const int stopped = runs.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_EQ(runs.load(), stopped);

  runs = 0;
  PeriodicWorker w;
  w.Start("test-worker", 600'000'000'000, [&] { ++runs; });  // 10 min: no second periodic run
  ASSERT_TRUE(WaitFor([&] { return runs.load() == 1; }));
  w.Wake();
  ASSERT_TRUE(WaitFor([&] { return runs.load() == 2; }));
  const auto t0 = std::chrono::steady_clock::now();
  w.Stop();  // waits for no period
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  EXPECT_EQ(runs.load(), 2);
}

TEST(PeriodicWorker, StopFinishesTheRunUnderWayAndDropsAPendingWake) {
  PeriodicWorker w;
  std::atomic<int> runs{0};
  std::atomic<bool> inside{false}, saw_stop{false};
  w.Start("test-worker", 0, [&] {
    ++runs;
    inside = true;
    while (!w.stopping()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    saw_stop = true;  // the run ends on its own after Stop, which waited for it
  });
  w.Wake();
  ASSERT_TRUE(WaitFor([&] { return inside.load(); }));
  w.Wake();  // pending while the run is under way: dropped by Stop
  w.Stop();
  EXPECT_TRUE(saw_stop.load());
  EXPECT_EQ(runs.load(), 1);
}

}  // namespace
}  // namespace mct::daemon
