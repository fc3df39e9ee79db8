// Detection cost per 640x480 image of the paper-r0.9 sim rig (20 consecutive frames x 5 cameras,
// rendered once):
// OpenCV aruco with default parameters, our full-frame detector, tracking mode (regions around
// predictions = exact projected corners + seeded +-2 px error) and tracking amortised with a full
// frame every 10th call. Counters: detection rate (found / visible per ground truth), corner RMS
// vs the exact projections (px), region pixel fraction. OpenCV runs single-threaded
// (cv::setNumThreads(1)) like one daemon detection thread per camera; MCT_BENCH_CV_THREADS
// overrides.
#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/roi_detector.h"

namespace {

using namespace mct;

struct Image {
  int camera = 0;
  cv::Mat gray;
  std::vector<MarkerObservation> visible;  // exact corners
  std::vector<PredictedMarker> predicted;  // visible + error
};

struct Data {
  sim::Scene scene;
  std::vector<Image> images;  // frame-major: all cameras of frame 0, then frame 1, ...
};

const Data& GetData() {
  static const Data data = [] {
    if (const char* t = std::getenv("MCT_BENCH_CV_THREADS"))
      cv::setNumThreads(std::atoi(t));
    else
      cv::setNumThreads(1);
    Data d;
    d.scene = *sim::MakePreset("paper-r0.9", 1);
    const sim::Renderer renderer(d.scene);
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> err(-2.0, 2.0);
    // 20 consecutive frames at the rig's 30 fps, from a mid-sequence start: markers turn in and
    // out of view at the rate the daemon sees, which sets how often a loss forces a full frame.
    const int frames = 20, first = 40;
    for (int f = 0; f < frames; ++f) {
      const int frame = first + f;
      for (int c = 0; c < static_cast<int>(d.scene.cameras.size()); ++c) {
        sim::RenderedView v = renderer.Render(c, frame);
        Image im{c, v.image, v.visible, {}};
        for (const auto& m : v.visible) {
          PredictedMarker p{m.id, m.corners};
          for (auto& x : p.corners) x += Eigen::Vector2d(err(rng), err(rng));
          im.predicted.push_back(p);
        }
        d.images.push_back(std::move(im));
      }
    }
    return d;
  }();
  return data;
}

// Accumulates detection rate and corner RMS against the exact corners (matched by id, and
// only if every corner is within 3 px: a wrong-place detection counts as missed).
struct Accuracy {
  int visible = 0, found = 0, corners = 0;
  double sq = 0.0;
  void Add(const std::vector<MarkerObservation>& truth, const std::vector<MarkerObservation>& det) {
    visible += static_cast<int>(truth.size());
    for (const auto& t : truth) {
      for (const auto& o : det) {
        if (o.id != t.id) continue;
        double s = 0.0, worst = 0.0;
        for (int i = 0; i < 4; ++i) {
          const double e = (o.corners[i] - t.corners[i]).squaredNorm();
          s += e;
          worst = std::max(worst, e);
        }
        if (worst > 9.0) continue;
        ++found;
        corners += 4;
        sq += s;
        break;
      }
    }
  }
  double rate() const { return visible ? static_cast<double>(found) / visible : 0.0; }
  void Report(benchmark::State& state) const {
    state.counters["rate"] = rate();
    state.counters["rms_px"] = corners ? std::sqrt(sq / corners) : 0.0;
    state.counters["visible"] = visible;
  }
};

std::vector<MarkerObservation> ToObservations(const std::vector<std::vector<cv::Point2f>>& corners,
                                              const std::vector<int>& ids) {
  std::vector<MarkerObservation> out(ids.size());
  for (size_t k = 0; k < ids.size(); ++k) {
    out[k].id = ids[k];
    for (int i = 0; i < 4; ++i) out[k].corners[i] = {corners[k][i].x, corners[k][i].y};
  }
  return out;
}

void BM_ArucoDefault(benchmark::State& state) {
  const Data& d = GetData();
  const cv::Ptr<cv::aruco::Dictionary> dict =
      GetDictionary(*DictionaryIdFromName(d.scene.dictionary));
  const cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  Accuracy acc;
  for (const Image& im : d.images) {
    cv::aruco::detectMarkers(im.gray, dict, corners, ids, params);
    acc.Add(im.visible, ToObservations(corners, ids));
  }
  size_t k = 0;
  for (auto _ : state) {
    cv::aruco::detectMarkers(d.images[k].gray, dict, corners, ids, params);
    benchmark::DoNotOptimize(ids.data());
    k = (k + 1) % d.images.size();
  }
  acc.Report(state);
}

void SetWindows(int which, MarkerDetectorOptions* o);

void FullFrame(benchmark::State& state, bool rescue_rejected);

// range(0): CornerRefinement; range(1): threshold windows (SetWindows).
void BM_FullFrame(benchmark::State& state) { FullFrame(state, false); }
// The same with MarkerDetectorOptions::rescue_rejected (OpenCV's undecoded candidates read again).
void BM_FullFrameRescue(benchmark::State& state) { FullFrame(state, true); }

void FullFrame(benchmark::State& state, bool rescue_rejected) {
  const Data& d = GetData();
  MarkerDetectorOptions o;
  o.dictionary = d.scene.dictionary;
  o.refinement = static_cast<CornerRefinement>(state.range(0));
  o.rescue_rejected = rescue_rejected;
  SetWindows(static_cast<int>(state.range(1)), &o);
  auto det = MarkerDetector::Create(o);
  std::vector<MarkerObservation> out;
  Accuracy acc;
  for (const Image& im : d.images) {
    (*det)->Detect(im.gray, &d.scene.cameras[im.camera].camera, &out);
    acc.Add(im.visible, out);
  }
  size_t k = 0;
  for (auto _ : state) {
    const Image& im = d.images[k];
    (*det)->Detect(im.gray, &d.scene.cameras[im.camera].camera, &out);
    benchmark::DoNotOptimize(out.data());
    k = (k + 1) % d.images.size();
  }
  acc.Report(state);
}

// Adaptive-threshold windows by index: OpenCV's default {3, 13, 23}, {13, 23}, {13}, {23}.
void SetWindows(int which, MarkerDetectorOptions* o) {
  constexpr int kMin[] = {3, 13, 13, 23}, kMax[] = {23, 23, 13, 23};
  o->threshold_window_min = kMin[which];
  o->threshold_window_max = kMax[which];
}

// range(0): full_frame_every_n (0 = pure region search, no on-loss full frames either);
// range(1): CornerRefinement; range(2): threshold windows (SetWindows, 0 = default);
// range(3): refine_tracked (tracked markers refined in place, not searched).
void BM_Tracking(benchmark::State& state) {
  const Data& d = GetData();
  MarkerDetectorOptions o;
  o.dictionary = d.scene.dictionary;
  o.refinement = static_cast<CornerRefinement>(state.range(1));
  if (state.range(2) > 0) SetWindows(static_cast<int>(state.range(2)), &o);
  TrackingDetectorOptions t;
  t.full_frame_every_n = static_cast<int>(state.range(0));
  t.full_frame_on_loss = t.full_frame_every_n > 0;
  t.refine_tracked = state.range(3) != 0;
  // MCT_BENCH_FIT_MID=1: EdgeLineOptions::fit_mid_level (experimental) on, for its cost.
  if (const char* v = std::getenv("MCT_BENCH_FIT_MID")) o.edge_lines.fit_mid_level = *v == '1';
  // One detector per camera, as the daemon's per-camera threads.
  const auto make = [&] {
    std::vector<std::unique_ptr<TrackingDetector>> v;
    for (size_t c = 0; c < d.scene.cameras.size(); ++c)
      v.push_back(std::move(TrackingDetector::Create(o, t).value()));
    return v;
  };
  std::vector<MarkerObservation> out;
  TrackingDetectSummary s;
  Accuracy acc;
  double roi_px = 0.0, full = 0.0, refined = 0.0, predicted = 0.0;
  auto dets = make();
  for (const Image& im : d.images) {
    dets[im.camera]->Detect(im.gray, &d.scene.cameras[im.camera].camera, im.predicted, &out, &s);
    acc.Add(im.visible, out);
    roi_px += s.full_frame ? im.gray.total() : s.roi_pixels;
    full += s.full_frame ? 1 : 0;
    refined += s.refined;
    predicted += s.predicted;
  }
  dets = make();
  size_t k = 0;
  for (auto _ : state) {
    const Image& im = d.images[k];
    dets[im.camera]->Detect(im.gray, &d.scene.cameras[im.camera].camera, im.predicted, &out, &s);
    benchmark::DoNotOptimize(out.data());
    k = (k + 1) % d.images.size();
  }
  acc.Report(state);
  state.counters["px_fraction"] = roi_px / (d.images.size() * d.images[0].gray.total());
  state.counters["full_frames"] = full / d.images.size();
  state.counters["refined"] = refined / std::max(1.0, predicted);
}

// The daemon's split (detector.full_frame_search: background), single-threaded: regions on every
// frame, and when a full frame is due the background detector (threshold windows range(1))
// searches the whole image; its CPU is counted here too. range(0): full_frame_every_n;
// range(2): refine_tracked.
void BM_TrackingBackground(benchmark::State& state) {
  const Data& d = GetData();
  MarkerDetectorOptions o;
  o.dictionary = d.scene.dictionary;
  MarkerDetectorOptions bo = o;
  SetWindows(static_cast<int>(state.range(1)), &bo);
  TrackingDetectorOptions t;
  t.full_frame_every_n = static_cast<int>(state.range(0));
  t.defer_full_frame = true;
  t.refine_tracked = state.range(2) != 0;
  auto background = MarkerDetector::Create(bo);
  const auto make = [&] {
    std::vector<std::unique_ptr<TrackingDetector>> v;
    for (size_t c = 0; c < d.scene.cameras.size(); ++c)
      v.push_back(std::move(TrackingDetector::Create(o, t).value()));
    return v;
  };
  std::vector<MarkerObservation> out, found;
  TrackingDetectSummary s;
  Accuracy acc, acc_background;
  double due = 0;
  auto dets = make();
  for (const Image& im : d.images) {
    const Camera* cam = &d.scene.cameras[im.camera].camera;
    dets[im.camera]->Detect(im.gray, cam, im.predicted, &out, &s);
    acc.Add(im.visible, out);
    due += s.full_frame_due ? 1 : 0;
    (*background)->Detect(im.gray, cam, &found);  // what each background search would find
    acc_background.Add(im.visible, found);
  }
  dets = make();
  size_t k = 0;
  for (auto _ : state) {
    const Image& im = d.images[k];
    const Camera* cam = &d.scene.cameras[im.camera].camera;
    dets[im.camera]->Detect(im.gray, cam, im.predicted, &out, &s);
    if (s.full_frame_due) (*background)->Detect(im.gray, cam, &found);
    benchmark::DoNotOptimize(out.data());
    k = (k + 1) % d.images.size();
  }
  acc.Report(state);
  state.counters["full_frames"] = due / d.images.size();
  state.counters["background_rate"] = acc_background.rate();
}

// Profiling aid: aruco on a crop of range(0) x range(0) px of the first image (fixed cost of one
// region search vs its per-pixel cost).
void BM_ArucoCrop(benchmark::State& state) {
  const Data& d = GetData();
  MarkerDetectorOptions o;
  o.dictionary = d.scene.dictionary;
  o.refinement = CornerRefinement::kNone;
  auto det = MarkerDetector::Create(o);
  const int side = static_cast<int>(state.range(0));
  std::vector<MarkerObservation> out;
  for (auto _ : state) {
    out.clear();
    (*det)->DetectInRegion(d.images[0].gray, cv::Rect(0, 0, side, side), nullptr, &out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["ns_per_px"] = benchmark::Counter(
      side * side, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

constexpr int kEdge = static_cast<int>(CornerRefinement::kEdgeLines);
constexpr int kNone = static_cast<int>(CornerRefinement::kNone);

BENCHMARK(BM_ArucoDefault)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FullFrame)
    ->Args({kEdge, 0})
    ->Args({kNone, 0})
    ->Args({kEdge, 1})
    ->Args({kEdge, 2})
    ->Args({kEdge, 3})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FullFrameRescue)->Args({kEdge, 0})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Tracking)
    ->Args({0, kEdge, 0, 1})
    ->Args({0, kEdge, 0, 0})
    ->Args({10, kEdge, 0, 1})
    ->Args({20, kEdge, 0, 1})
    ->Args({0, kNone, 0, 0})
    ->Args({0, kEdge, 1, 0})
    ->Args({0, kEdge, 2, 0})
    ->Args({0, kEdge, 3, 0})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackingBackground)
    ->Args({10, 0, 1})
    ->Args({10, 0, 0})
    ->Args({10, 2, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ArucoCrop)->Arg(32)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
