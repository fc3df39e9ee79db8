// The warm tracking path (and the marker prediction) must not touch the heap: global operator new
// is counted while a primed ObjectTracker / MultiObjectTracker tracks frame sets (inputs are
// rendered beforehand), and while a TrackingDetector refines tracked markers in place.
#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include <gtest/gtest.h>

#include "core/markers/dictionary.h"
#include "core/markers/roi_detector.h"
#include "core/tracking/multi_tracker.h"
#include "core/tracking/tracker.h"
#include "tests/support/markers_synth.h"
#include "tests/support/tracking_synth.h"

// The replacement new/delete pair malloc/free, which GCC cannot see through when inlining.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace mct {
namespace {

constexpr int64_t kFrameNs = 33'333'333;

TEST(TrackingAlloc, WarmTrackDoesNotAllocate) {
  synth::TrackingSynthOptions o;
  o.num_objects = 2;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  std::mt19937_64 rng(5);
  std::vector<synth::PerCamera> frames;
  for (int f = 0; f < 30; ++f)
    frames.push_back(synth::Render(
        rig, {synth::TruthPose(rig, 0, f / 30.0), synth::TruthPose(rig, 1, f / 30.0)}, 0.3, &rng));
  // One outlier marker in a late frame, so the rejection path runs too.
  frames[20][1].front().corners[0] += Eigen::Vector2d(12.0, 0.0);

  ObjectTracker tracker(rig.calibration, 0, {});
  auto multi = MultiObjectTracker::Create(rig.calibration, {});
  ASSERT_TRUE(multi.ok());
  std::vector<TrackSummary> out;
  std::vector<MarkerPrediction> predicted;
  predicted.reserve(16);  // every marker of both objects
  int predictions = 0;
  ASSERT_TRUE(tracker.Track(frames[0], 0).has_pose);  // cold start (allowed to allocate)
  multi->Track(frames[0], 0, &out);
  int poses = 0;
  const long before = g_allocations.load();
  for (int f = 1; f < 30; ++f) {
    const TrackSummary s = tracker.Track(frames[f], f * kFrameNs);
    poses += s.has_pose && !s.cold_start;
    multi->Track(frames[f], f * kFrameNs, &out);
    poses += out[0].has_pose && out[1].has_pose;
    for (int c = 0; c < 5; ++c) {
      tracker.PredictMarkerCorners((f + 1) * kFrameNs, c, &predicted);
      multi->PredictMarkerCorners((f + 1) * kFrameNs, c, &predicted);
      predictions += static_cast<int>(predicted.size());
    }
  }
  const long allocations = g_allocations.load() - before;
  EXPECT_EQ(poses, 2 * 29);
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(predictions, 29 * 5);
}

// Steady-state detection: every predicted marker tracked and refined in place, no region search
// (OpenCV's aruco allocates inside every search: with one prediction marked imprecise, so that it
// is searched, the same loop allocated ~250 times per call).
TEST(TrackingAlloc, RefiningTrackedMarkersDoesNotAllocate) {
  std::mt19937_64 rng(3);
  std::vector<test::SynthMarker> marks = {{3, test::RandomMarkerQuad(rng, {70, 80}, 24.0, 45.0)},
                                          {7, test::RandomMarkerQuad(rng, {200, 150}, 40.0, 30.0)}};
  test::SynthOptions so;
  so.width = 320;
  so.height = 240;
  const cv::Mat image = test::RenderSynthMarkers(*DictionaryIdFromName("4X4_50"), marks, so, 4);
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;
  auto det = TrackingDetector::Create(MarkerDetectorOptions{}, to);
  ASSERT_TRUE(det.ok());
  std::vector<PredictedMarker> pred;
  for (const auto& m : marks) pred.push_back({m.id, m.corners});
  for (auto& p : pred)
    for (auto& c : p.corners) c += Eigen::Vector2d(0.8, -0.6);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  for (int k = 0; k < 3; ++k) (*det)->Detect(image, nullptr, pred, &out, &sum);  // warm up
  ASSERT_EQ(sum.refined, 2);
  const long before = g_allocations.load();
  int refined = 0;
  for (int k = 0; k < 20; ++k) {
    (*det)->Detect(image, nullptr, pred, &out, &sum);
    refined += sum.refined;
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(refined, 40);
  EXPECT_EQ(out.size(), 2u);
}

TEST(TrackingAlloc, CounterWorks) {
  const long before = g_allocations.load();
  auto* v = new std::vector<int>(100);
  delete v;
  EXPECT_GE(g_allocations.load() - before, 2);
}

}  // namespace
}  // namespace mct
