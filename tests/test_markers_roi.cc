// TrackingDetector: region search equals full-frame detection on simulated rigs (predictions =
// exact projected corners + seeded error), the full-frame schedule (periodic, on loss, on
// request, no predictions), new markers, image-edge clipping, region merging, perimeter limits.
#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/dictionary.h"
#include "core/markers/roi_detector.h"
#include "tests/support/markers_synth.h"

namespace mct {
namespace {

std::unique_ptr<TrackingDetector> MakeTracking(const TrackingDetectorOptions& t,
                                               const std::string& dict = "DICT_4X4_50",
                                               double min_perimeter_rate = 0.03,
                                               bool rescue_rejected = false) {
  MarkerDetectorOptions o;
  o.dictionary = dict;
  o.min_perimeter_rate = min_perimeter_rate;
  o.rescue_rejected = rescue_rejected;
  auto det = TrackingDetector::Create(o, t);
  EXPECT_TRUE(det.ok()) << (det.ok() ? "" : det.error().message);
  return det.ok() ? std::move(det.value()) : nullptr;
}

// Exact corners + uniform error in [-err, err] px per coordinate.
std::vector<PredictedMarker> Predict(const std::vector<MarkerObservation>& truth, double err,
                                     std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-err, err);
  std::vector<PredictedMarker> p;
  for (const auto& t : truth) {
    PredictedMarker m{t.id, t.corners};
    for (auto& c : m.corners) c += Eigen::Vector2d(u(rng), u(rng));
    p.push_back(m);
  }
  return p;
}

double MaxCornerDiff(const MarkerObservation& a, const MarkerObservation& b) {
  double d = 0.0;
  for (int i = 0; i < 4; ++i) d = std::max(d, (a.corners[i] - b.corners[i]).norm());
  return d;
}

const MarkerObservation* FindId(const std::vector<MarkerObservation>& v, int id) {
  for (const auto& o : v)
    if (o.id == id) return &o;
  return nullptr;
}

// Every region detection is a full-frame detection with the same corners, and every full-frame
// detection of a predicted id is found in the regions. Returns the number compared.
int ExpectRegionsEqualFull(const sim::Scene& scene, int frames, uint64_t seed,
                           bool rescue_rejected = false) {
  const sim::Renderer renderer(scene);
  MarkerDetectorOptions mo;
  mo.dictionary = scene.dictionary;
  mo.rescue_rejected = rescue_rejected;
  auto full = MarkerDetector::Create(mo);
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;      // never periodic and, with the next line, every call with
  to.full_frame_on_loss = false;  // predictions searches regions (GT lists undetectable ones)
  to.refine_tracked = false;      // every prediction searched (TrackedMarkersRefinedInPlace...)
  to.missed_search_every_n = 1;   // ... on every call
  auto track = MakeTracking(to, scene.dictionary, 0.03, rescue_rejected);
  std::mt19937_64 rng(seed);
  int compared = 0;
  std::vector<MarkerObservation> roi_out;
  for (int f = 0; f < frames; ++f) {
    const int frame = f * scene.num_frames / frames;
    for (int c = 0; c < static_cast<int>(scene.cameras.size()); ++c) {
      const sim::RenderedView view = renderer.Render(c, frame);
      const Camera* cam = &scene.cameras[c].camera;
      const auto full_out = (*full)->Detect(view.image, cam);
      const auto pred = Predict(view.visible, 3.0, rng);
      TrackingDetectSummary s;
      track->Detect(view.image, cam, pred, &roi_out, &s);
      if (pred.empty()) {
        EXPECT_TRUE(s.full_frame);
        continue;
      }
      EXPECT_FALSE(s.full_frame) << "frame " << frame << " camera " << c;
      EXPECT_GT(s.rois, 0);
      EXPECT_LT(s.roi_pixels, view.image.rows * view.image.cols);
      EXPECT_TRUE(std::is_sorted(roi_out.begin(), roi_out.end(),
                                 [](const auto& a, const auto& b) { return a.id < b.id; }));
      for (const auto& r : roi_out) {
        const MarkerObservation* m = FindId(full_out, r.id);
        EXPECT_NE(m, nullptr) << "region-only marker " << r.id << " frame " << frame;
        if (!m) continue;
        EXPECT_LT(MaxCornerDiff(*m, r), 0.01) << r.id << " frame " << frame << " cam " << c;
        ++compared;
      }
      int found = 0;
      for (const auto& p : pred) {
        const MarkerObservation* m = FindId(full_out, p.id);
        if (!m) continue;
        ++found;
        EXPECT_NE(FindId(roi_out, p.id), nullptr) << p.id << " frame " << frame << " cam " << c;
      }
      EXPECT_EQ(s.predicted, static_cast<int>(pred.size()));
      EXPECT_EQ(s.found_predicted, found);
    }
  }
  return compared;
}

TEST(TrackingDetector, RegionsEqualFullFramePaperRig) {
  auto scene = sim::MakePreset("paper-r0.9", 3);
  ASSERT_TRUE(scene.ok());
  EXPECT_GT(ExpectRegionsEqualFull(*scene, 4, 11), 20);
}

// With OpenCV's undecoded candidates read again (MarkerDetectorOptions::rescue_rejected), on
// the 1.3 m rig where that adds the most markers (10-15 px).
TEST(TrackingDetector, RegionsEqualFullFrameRescued) {
  auto scene = sim::MakePreset("paper-r1.3", 3);
  ASSERT_TRUE(scene.ok());
  EXPECT_GT(ExpectRegionsEqualFull(*scene, 4, 11, true), 20);
}

TEST(TrackingDetector, RegionsEqualFullFrameBox) {
  auto scene = sim::MakePreset("box", 5);
  ASSERT_TRUE(scene.ok());
  EXPECT_GT(ExpectRegionsEqualFull(*scene, 3, 12), 15);
}

// A static synthetic image with markers 3, 7, 21 at known places.
struct SynthScene {
  cv::Mat image;
  std::vector<MarkerObservation> truth;
};
SynthScene MakeSynth(int width, int height, const std::vector<std::pair<int, Eigen::Vector2d>>& m,
                     double side = 30.0) {
  std::vector<test::SynthMarker> marks;
  SynthScene s;
  for (const auto& [id, tl] : m) {
    test::SynthMarker sm;
    sm.id = id;
    sm.corners = {tl, tl + Eigen::Vector2d(side, 1), tl + Eigen::Vector2d(side + 1, side),
                  tl + Eigen::Vector2d(-1, side - 1)};
    marks.push_back(sm);
    s.truth.push_back({id, sm.corners});
  }
  test::SynthOptions so;
  so.width = width;
  so.height = height;
  s.image = test::RenderSynthMarkers(*DictionaryIdFromName("4X4_50"), marks, so, 7);
  return s;
}

std::vector<PredictedMarker> Exact(const std::vector<MarkerObservation>& truth) {
  std::vector<PredictedMarker> p;
  for (const auto& t : truth) p.push_back({t.id, t.corners});
  return p;
}

// Calls Detect `calls` times on a two-marker image with exact predictions; which calls searched
// the full frame. Every call must find both markers (regions: two of them).
std::vector<bool> FullFrameSchedule(TrackingDetector* track, const SynthScene& s, int calls) {
  const auto pred = Exact(s.truth);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  std::vector<bool> full;
  for (int k = 0; k < calls; ++k) {
    track->Detect(s.image, nullptr, pred, &out, &sum);
    full.push_back(sum.full_frame);
    EXPECT_EQ(sum.predicted, 2);
    EXPECT_EQ(sum.found_predicted, 2);
    EXPECT_EQ(out.size(), 2u);
    if (out.size() == 2u) {
      EXPECT_EQ(out[0].id, 3);
      EXPECT_EQ(out[1].id, 7);
    }
    // The first call searches both regions; later ones refine the tracked markers in place.
    EXPECT_EQ(sum.rois, sum.full_frame || k > 0 ? 0 : 2) << k;
    EXPECT_EQ(sum.refined, sum.full_frame || k == 0 ? 0 : 2) << k;
  }
  return full;
}

TEST(TrackingDetector, PeriodicRequestedAndEmptyFullFrames) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 3;
  auto track = MakeTracking(to);
  EXPECT_EQ(FullFrameSchedule(track.get(), s, 7),
            (std::vector<bool>{false, false, true, false, false, true, false}));
  const auto pred = Exact(s.truth);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  track->RequestFullFrame();
  track->Detect(s.image, nullptr, pred, &out, &sum);
  EXPECT_TRUE(sum.full_frame);
  track->Detect(s.image, nullptr, {}, &out, &sum);  // no predictions
  EXPECT_TRUE(sum.full_frame);
  EXPECT_EQ(out.size(), 2u);
  track->Detect(s.image, nullptr, pred, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
}

TEST(TrackingDetector, PhaseShiftsThePeriodicFullFrame) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 4;
  to.full_frame_phase = 2;
  auto track = MakeTracking(to);
  EXPECT_EQ(FullFrameSchedule(track.get(), s, 7),
            (std::vector<bool>{false, true, false, false, false, true, false}));
  to.full_frame_phase = 4;  // must be < n
  std::string why;
  EXPECT_FALSE(to.Check(&why));
  EXPECT_NE(why.find("full_frame_phase"), std::string::npos);
}

TEST(TrackingDetector, LostMarkerForcesOneFullFrame) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;
  auto track = MakeTracking(to);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  track->Detect(s.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(sum.found_predicted, 2);
  // id 21 predicted in empty image space but never detected: not a loss (it may be too oblique
  // to decode), so no full frame follows.
  auto pred = Exact(s.truth);
  pred.push_back({21, pred[0].corners});
  for (auto& c : pred.back().corners) c += Eigen::Vector2d(100, 120);
  track->Detect(s.image, nullptr, pred, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(sum.predicted, 3);
  EXPECT_EQ(sum.found_predicted, 2);
  EXPECT_EQ(sum.lost, 0);
  // 7 predicted beyond the margin: lost in its region, found by the next (full-frame) call.
  auto far = Exact(s.truth);
  for (auto& c : far[1].corners) c += Eigen::Vector2d(60, -60);
  track->Detect(s.image, nullptr, far, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(sum.found_predicted, 1);
  EXPECT_EQ(sum.lost, 1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].id, 3);
  track->Detect(s.image, nullptr, far, &out, &sum);
  EXPECT_TRUE(sum.full_frame);  // on loss
  EXPECT_EQ(out.size(), 2u);
  track->Detect(s.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  // A loss on a full-frame call (7 left the view) does not force another full frame.
  const SynthScene gone = MakeSynth(320, 240, {{3, {30, 30}}});
  track->RequestFullFrame();
  track->Detect(gone.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_TRUE(sum.full_frame);
  EXPECT_EQ(sum.lost, 1);
  track->Detect(gone.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(sum.lost, 0);  // 7 was not detected on the previous call
}

// defer_full_frame (the daemon's background discovery): no call but one without predictions
// searches the full frame; the periodic and on-loss ones are reported as due instead, on the
// very call whose image should be searched, and count as done.
TEST(TrackingDetector, DeferredFullFramesAreReportedNotRun) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}, {21, {220, 20}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 3;
  to.defer_full_frame = true;
  auto track = MakeTracking(to);
  auto pred = Exact(s.truth);
  pred.pop_back();  // 21 is new: only a full frame would find it
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  std::vector<bool> due;
  for (int k = 0; k < 6; ++k) {
    track->Detect(s.image, nullptr, pred, &out, &sum);
    EXPECT_FALSE(sum.full_frame) << k;
    EXPECT_EQ(sum.rois + sum.refined, 2) << k;
    EXPECT_EQ(FindId(out, 21), nullptr) << k;
    due.push_back(sum.full_frame_due);
  }
  EXPECT_EQ(due, (std::vector<bool>{false, false, true, false, false, true}));
  // 7 predicted beyond its margin: lost, and due on this same call; the counter restarts.
  auto far = pred;
  for (auto& c : far[1].corners) c += Eigen::Vector2d(60, -60);
  track->Detect(s.image, nullptr, far, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(sum.lost, 1);
  EXPECT_TRUE(sum.full_frame_due);
  track->Detect(s.image, nullptr, pred, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_FALSE(sum.full_frame_due);
  // Without predictions the call still searches the full frame itself.
  track->Detect(s.image, nullptr, {}, &out, &sum);
  EXPECT_TRUE(sum.full_frame);
  EXPECT_FALSE(sum.full_frame_due);
  EXPECT_NE(FindId(out, 21), nullptr);
}

// A prediction not found on its last 2 calls is searched on every 3rd call only; found again, it
// is searched (refined) every call.
TEST(TrackingDetector, RepeatedlyMissedPredictionsAreSearchedLessOften) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}});
  const SynthScene without7 = MakeSynth(320, 240, {{3, {30, 30}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;
  to.full_frame_on_loss = false;
  auto track = MakeTracking(to);
  const auto pred = Exact(s.truth);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  std::vector<int> skipped;
  for (int k = 0; k < 8; ++k) {
    track->Detect(without7.image, nullptr, pred, &out, &sum);
    EXPECT_EQ(sum.predicted, 2);
    EXPECT_EQ(sum.found_predicted, 1);
    EXPECT_EQ(sum.rois, (k == 0 ? 2 : 1) - sum.skipped) << k;  // 3: refined after the first call
    skipped.push_back(sum.skipped);
  }
  // Missed on calls 0, 1 (searched), then searched when its miss count is a multiple of 3.
  EXPECT_EQ(skipped, (std::vector<int>{0, 0, 1, 0, 1, 1, 0, 1}));
  // 7 appears: found at the latest on its next search, then tracked every call.
  int k = 0;
  for (; k < 3; ++k) {
    track->Detect(s.image, nullptr, pred, &out, &sum);
    if (FindId(out, 7)) break;
  }
  EXPECT_LT(k, 3);
  for (int j = 0; j < 3; ++j) {
    track->Detect(s.image, nullptr, pred, &out, &sum);
    EXPECT_EQ(out.size(), 2u);
    EXPECT_EQ(sum.skipped, 0);
    EXPECT_EQ(sum.refined, 2);
  }
  // 1: every call searches.
  to.missed_search_every_n = 1;
  auto every = MakeTracking(to);
  for (int j = 0; j < 5; ++j) {
    every->Detect(without7.image, nullptr, pred, &out, &sum);
    EXPECT_EQ(sum.skipped, 0);
  }
  to.missed_search_every_n = 0;
  std::string why;
  EXPECT_FALSE(to.Check(&why));
}

TEST(TrackingDetector, NewMarkersOnlyAtFullFrame) {
  const SynthScene s = MakeSynth(320, 240, {{3, {30, 30}}, {7, {200, 150}}, {21, {220, 20}}});
  TrackingDetectorOptions to;
  to.full_frame_every_n = 4;
  auto track = MakeTracking(to);
  auto pred = Exact(s.truth);
  pred.pop_back();  // 21 is new to the tracker
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  for (int k = 0; k < 4; ++k) {
    track->Detect(s.image, nullptr, pred, &out, &sum);
    EXPECT_EQ(sum.full_frame, k == 3);
    EXPECT_EQ(FindId(out, 21) != nullptr, k == 3) << k;
    EXPECT_NE(FindId(out, 3), nullptr);
    EXPECT_NE(FindId(out, 7), nullptr);
  }
}

TEST(TrackingDetector, ClipsRegionsAtImageEdgesAndMatchesFullFrame) {
  // Markers 4-6 px from the left/top and right/bottom borders.
  const SynthScene s = MakeSynth(200, 150, {{3, {6, 5}}, {7, {163, 114}}});
  auto full = MarkerDetector::Create(MarkerDetectorOptions{});
  const auto full_out = (*full)->Detect(s.image);
  ASSERT_EQ(full_out.size(), 2u);
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;
  to.refine_tracked = false;  // regions every call
  auto track = MakeTracking(to);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  track->Detect(s.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  ASSERT_EQ(sum.rois, 2);
  const cv::Rect frame(0, 0, 200, 150);
  for (const cv::Rect& r : track->last_regions()) EXPECT_EQ(r & frame, r);
  EXPECT_EQ(track->last_regions()[0].tl(), cv::Point(0, 0));
  EXPECT_EQ(track->last_regions()[1].br(), cv::Point(200, 150));
  ASSERT_EQ(out.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(out[k].id, full_out[k].id);
    EXPECT_LT(MaxCornerDiff(out[k], full_out[k]), 0.01);
  }
  // Entirely outside the image: dropped, not counted as a loss.
  std::vector<PredictedMarker> outside = Exact(s.truth);
  for (auto& c : outside[0].corners) c += Eigen::Vector2d(-500, 0);
  track->Detect(s.image, nullptr, outside, &out, &sum);
  EXPECT_EQ(sum.predicted, 1);
  EXPECT_EQ(sum.rois, 1);
  track->Detect(s.image, nullptr, outside, &out, &sum);
  EXPECT_FALSE(sum.full_frame);
}

PredictedMarker Square(int id, double x, double y, double side) {
  return {id,
          {Eigen::Vector2d(x, y), Eigen::Vector2d(x + side, y), Eigen::Vector2d(x + side, y + side),
           Eigen::Vector2d(x, y + side)}};
}

TEST(TrackingDetector, MergesOverlappingRegions) {
  TrackingDetectorOptions to;
  to.margin_fraction = 0.0;
  to.min_margin_px = 10.0;
  std::vector<cv::Rect> boxes;
  std::vector<int> ids;
  // A and B overlap; merged AB then overlaps C; D is far away.
  const std::vector<PredictedMarker> p = {Square(1, 100, 100, 20), Square(2, 125, 100, 20),
                                          Square(3, 160, 138, 20), Square(4, 400, 300, 20)};
  TrackingDetector::ComputeRegions(p, cv::Size(640, 480), to, &boxes, &ids);
  ASSERT_EQ(boxes.size(), 2u);
  EXPECT_EQ(boxes[0], cv::Rect(90, 90, 101, 79));  // [90, 190] x [90, 168]
  EXPECT_EQ(boxes[1], cv::Rect(390, 290, 41, 41));
  EXPECT_EQ(ids, (std::vector<int>{1, 2, 3, 4}));
  // Without B, A and C do not overlap.
  TrackingDetector::ComputeRegions(std::vector<PredictedMarker>{p[0], p[2]}, cv::Size(640, 480), to,
                                   &boxes, &ids);
  EXPECT_EQ(boxes.size(), 2u);

  // Two nearby real markers: one merged region, each reported once.
  const SynthScene s = MakeSynth(320, 240, {{3, {100, 100}}, {7, {140, 110}}});
  auto track = MakeTracking(TrackingDetectorOptions{.full_frame_every_n = 0});
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  auto pred = Exact(s.truth);
  pred.push_back(pred[0]);  // duplicate prediction of 3
  track->Detect(s.image, nullptr, pred, &out, &sum);
  EXPECT_EQ(sum.rois, 1);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].id, 3);
  EXPECT_EQ(out[1].id, 7);
}

TEST(TrackingDetector, RegionKeepsFullFramePerimeterLimits) {
  // min_perimeter_rate 0.25 of 320 px = 80 px perimeter: an 18 px marker is too small for the
  // full frame; a region of ~66 px would allow 16 px perimeters if the rate were relative.
  const SynthScene s = MakeSynth(320, 240, {{3, {40, 40}}, {7, {200, 120}}}, 18.0);
  auto big = MakeSynth(320, 240, {{3, {40, 40}}}, 40.0);
  TrackingDetectorOptions to;
  to.full_frame_every_n = 0;
  to.full_frame_on_loss = false;
  auto track = MakeTracking(to, "DICT_4X4_50", 0.25);
  std::vector<MarkerObservation> out;
  TrackingDetectSummary sum;
  track->Detect(s.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_FALSE(sum.full_frame);
  EXPECT_TRUE(out.empty());
  EXPECT_TRUE(track->detector().Detect(s.image).empty());
  track->Detect(big.image, nullptr, Exact(big.truth), &out, &sum);  // large enough: found
  EXPECT_FALSE(sum.full_frame);
  EXPECT_EQ(out.size(), 1u);
  // The same 18 px markers are found with the default rate (so the test above is meaningful).
  auto lax = MakeTracking(to);
  lax->Detect(s.image, nullptr, Exact(s.truth), &out, &sum);
  EXPECT_EQ(out.size(), 2u);
}

TEST(TrackingDetector, OptionsAreValidated) {
  TrackingDetectorOptions to;
  std::string why;
  EXPECT_TRUE(to.Check(&why));
  to.full_frame_every_n = -1;
  EXPECT_FALSE(to.Check(&why));
  EXPECT_NE(why.find("full_frame_every_n"), std::string::npos);
  to = TrackingDetectorOptions{};
  to.min_margin_px = -1;
  EXPECT_FALSE(TrackingDetector::Create(MarkerDetectorOptions{}, to).ok());
  MarkerDetectorOptions bad;
  bad.dictionary = "nope";
  EXPECT_FALSE(TrackingDetector::Create(bad, TrackingDetectorOptions{}).ok());
}

}  // namespace
}  // namespace mct
