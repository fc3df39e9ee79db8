// Corner accuracy of the detector's refinements on rendered frames of the simulator (exact
// projected corners as truth): kEdgeLines (camera passed) vs OpenCV's SUBPIX / CONTOUR / NONE.
// Inward bias = (detected - true) . unit(true centre - true corner), positive = towards the
// marker centre; views with more than 70 deg between the marker normal and the view ray excluded.
#include <algorithm>
#include <cstdio>
#include <map>

#include <gtest/gtest.h>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "tests/support/markers_synth.h"

namespace mct {
namespace {

struct MethodResult {
  std::vector<double> inward, errors;
  int fallbacks = 0;
  int missed = 0;  // visible (<= 70 deg) markers not detected
};

const std::vector<std::pair<const char*, CornerRefinement>> kMethods = {
    {"edge-lines", CornerRefinement::kEdgeLines},
    {"subpix", CornerRefinement::kSubpix},
    {"contour", CornerRefinement::kContour},
    {"none", CornerRefinement::kNone}};

std::map<std::string, MethodResult> Measure(const std::string& preset, int frames, int stride) {
  auto scene = sim::MakePreset(preset, 3);
  EXPECT_TRUE(scene.ok()) << (scene.ok() ? "" : scene.error().message);
  std::map<std::string, MethodResult> out;
  if (!scene.ok()) return out;
  const sim::Renderer renderer(*scene);
  std::vector<std::unique_ptr<MarkerDetector>> detectors;
  for (const auto& [name, r] : kMethods) {
    MarkerDetectorOptions o;
    o.dictionary = scene->dictionary;
    o.refinement = r;
    auto det = MarkerDetector::Create(o);
    EXPECT_TRUE(det.ok());
    detectors.push_back(std::move(det.value()));
  }
  for (int f = 0; f < frames; ++f) {
    const int frame = f * stride;
    for (size_t ci = 0; ci < scene->cameras.size(); ++ci) {
      const Camera& cam = scene->cameras[ci].camera;
      const sim::RenderedView view = renderer.Render(static_cast<int>(ci), frame);
      for (size_t k = 0; k < kMethods.size(); ++k) {
        const auto obs = detectors[k]->Detect(view.image, &cam);
        MethodResult& res = out[kMethods[k].first];
        for (size_t v = 0; v < view.visible.size(); ++v) {
          if (view.view_angle_deg[v] > 70.0) continue;
          const auto it = std::find_if(obs.begin(), obs.end(), [&](const MarkerObservation& o) {
            return o.id == view.visible[v].id;
          });
          if (it == obs.end()) {
            ++res.missed;
            continue;
          }
          test::AccumulateCornerErrors(view.visible[v].corners, it->corners, &res.inward,
                                       &res.errors);
        }
      }
    }
  }
  for (size_t k = 0; k < kMethods.size(); ++k)
    out[kMethods[k].first].fallbacks = detectors[k]->edge_line_fallbacks();
  return out;
}

void CheckPreset(const std::string& preset, int frames, int stride) {
  const auto results = Measure(preset, frames, stride);
  ASSERT_EQ(results.size(), kMethods.size());
  std::printf("%s, %d frames x all cameras (view angle <= 70 deg)\n", preset.c_str(), frames);
  std::printf(
      "| method | markers | missed | fallbacks | mean inward bias px | RMS px | p95 px |\n");
  std::map<std::string, test::CornerErrorStats> stats;
  for (const auto& [name, r] : kMethods) {
    const MethodResult& m = results.at(name);
    stats[name] = test::SummariseCornerErrors(m.inward, m.errors);
    const auto& s = stats[name];
    std::printf("| %s | %d | %d | %d | %+.3f | %.3f | %.3f |\n", name, s.markers, m.missed,
                m.fallbacks, s.mean_inward_px, s.rms_px, s.p95_px);
  }
  const auto& ours = stats["edge-lines"];
  EXPECT_GE(ours.markers, 50) << "too few detections to measure";
  EXPECT_EQ(ours.markers, stats["none"].markers);  // refinement never loses a detection
  EXPECT_LE(results.at("edge-lines").fallbacks, std::max(1, ours.markers / 100));
  EXPECT_LE(std::abs(ours.mean_inward_px), 0.05);
  EXPECT_LE(ours.rms_px, 0.25);
  EXPECT_LT(ours.rms_px, stats["subpix"].rms_px);
  EXPECT_LT(ours.rms_px, stats["contour"].rms_px);
}

TEST(MarkerAccuracy, PaperR09) { CheckPreset("paper-r0.9", 20, 13); }

TEST(MarkerAccuracy, Fisheye) { CheckPreset("fisheye", 20, 13); }

// Small markers (paper replica at 1.3 m: 12-18 px, 2-3 px modules, 0.8 px blur): the marker size
// itself must be unbiased, since every camera distance scales with it (0.2 % = 2.6 mm at 1.3 m).
// Mean relative side-length error over markers < 18 px seen at <= 55 deg, with the default
// estimator and with the plain min / max levels (no small-module corrections), which shrink them.
struct SizeBias {
  double relative = 0.0, inward_px = 0.0;
  int markers = 0;
  int large = 0, small = 0;  // markers more than 1 % too large / too small
};
SizeBias SmallMarkerBias(const EdgeLineOptions& edge, bool rescue_rejected = false) {
  auto scene = sim::MakePreset("paper-r1.3", 3);
  EXPECT_TRUE(scene.ok());
  SizeBias out;
  if (!scene.ok()) return out;
  const sim::Renderer renderer(*scene);
  MarkerDetectorOptions o;
  o.dictionary = scene->dictionary;
  o.edge_lines = edge;
  o.rescue_rejected = rescue_rejected;
  auto det = MarkerDetector::Create(o);
  EXPECT_TRUE(det.ok());
  std::vector<double> inward, errors;
  for (int f = 0; f < 40; ++f)
    for (size_t ci = 0; ci < scene->cameras.size(); ++ci) {
      const sim::RenderedView view = renderer.Render(static_cast<int>(ci), f * 7);
      const auto obs = (*det)->Detect(view.image, &scene->cameras[ci].camera);
      for (size_t v = 0; v < view.visible.size(); ++v) {
        const auto& t = view.visible[v].corners;
        double side = 0.0, measured = 0.0;
        const auto it = std::find_if(obs.begin(), obs.end(), [&](const MarkerObservation& m) {
          return m.id == view.visible[v].id;
        });
        if (it == obs.end() || view.view_angle_deg[v] > 55.0) continue;
        for (int l = 0; l < 4; ++l) {
          side += 0.25 * (t[(l + 1) % 4] - t[l]).norm();
          measured += 0.25 * (it->corners[(l + 1) % 4] - it->corners[l]).norm();
        }
        if (side >= 18.0) continue;
        out.relative += (measured - side) / side;
        out.large += (measured - side) / side > 0.01;
        out.small += (measured - side) / side < -0.01;
        ++out.markers;
        test::AccumulateCornerErrors(t, it->corners, &inward, &errors);
      }
    }
  if (out.markers > 0) out.relative /= out.markers;
  out.inward_px = test::SummariseCornerErrors(inward, errors).mean_inward_px;
  return out;
}

TEST(MarkerAccuracy, SmallMarkersAreNotShrunk) {
  const SizeBias ours = SmallMarkerBias({});
  EdgeLineOptions plain;
  plain.symmetric_level_px = 0.0;
  plain.correct_bit_lift = false;
  const SizeBias old = SmallMarkerBias(plain);
  std::printf(
      "markers < 18 px: size %+.3f %% inward %+.4f px (%d); plain levels %+.3f %% %+.4f px\n",
      ours.relative * 100, ours.inward_px, ours.markers, old.relative * 100, old.inward_px);
  ASSERT_GE(ours.markers, 200);
  // Measured -0.008 %; the one-offset-per-marker correction before the per-sample blur model
  // left -0.045 % (foreshortened sides 0.07 px inward: 1.4 mm camera error at 1.3 m).
  EXPECT_LT(std::abs(ours.relative), 0.0002);
  EXPECT_LT(std::abs(ours.inward_px), 0.008);
  EXPECT_LT(old.relative, -0.001);  // what the corrections remove (measured -0.15 %)
}

// The markers MarkerDetectorOptions::rescue_rejected adds are steep and blurred 12-14 px views
// with no clear sample for the symmetric threshold: their border never reaches the print's black
// and every side went outwards (+0.035 % with the rescue, docs/benchmarks.md "The rescued
// markers' bias"). EdgeLineOptions::dark_from_interior (experimental, off) reads the black in
// their solid black modules instead; this holds it to the same limit as the default detector.
TEST(MarkerAccuracy, RescuedSmallMarkersAreNotGrownWithTheInteriorDark) {
  EdgeLineOptions interior;
  interior.dark_from_interior = true;
  const SizeBias on = SmallMarkerBias(interior, true);
  const SizeBias off = SmallMarkerBias({}, true);
  std::printf("rescue on, markers < 18 px: interior dark %+.3f %% (%d), without %+.3f %% (%d)\n",
              on.relative * 100, on.markers, off.relative * 100, off.markers);
  ASSERT_GE(on.markers, 400);                // the default detector finds 336 of them
  EXPECT_LT(std::abs(on.relative), 0.0002);  // measured -0.005 %
  EXPECT_LT(std::abs(on.inward_px), 0.008);
  EXPECT_GT(off.relative, 0.0002);  // what it removes (measured +0.035 %)
}

// EdgeLineOptions::fit_mid_level (experimental, off; core/markers/edge_mid.cc): every small
// marker's threshold at the print's mid level fitted to its edge band through the blur model.
// With the rescue on it brings the rescued markers to the default detector's bound (+0.035 ->
// +0.016 %, markers > 1 % large 14 -> 0); it is off because without the rescue it moves the
// default markers -0.008 -> +0.038 % and the 45-71 deg views (not in this measure) inwards by
// 0.2-0.6 % (docs/benchmarks.md "The fitted mid level, fast").
TEST(MarkerAccuracy, FittedMidLevelKeepsRescuedSmallMarkersTrue) {
  EdgeLineOptions mid;
  mid.fit_mid_level = true;
  const SizeBias on = SmallMarkerBias(mid, true);
  const SizeBias off = SmallMarkerBias({}, true);
  std::printf(
      "rescue on, markers < 18 px: fitted mid level %+.3f %% %+.4f px (%d, > 1 %%: %d, < -1 %%: "
      "%d), without %+.3f %% %+.4f px (%d, > 1 %%: %d, < -1 %%: %d)\n",
      on.relative * 100, on.inward_px, on.markers, on.large, on.small, off.relative * 100,
      off.inward_px, off.markers, off.large, off.small);
  ASSERT_GE(on.markers, 400);                // the default detector finds 336 of them
  EXPECT_LT(std::abs(on.relative), 0.0002);  // measured +0.016 %
  EXPECT_LT(std::abs(on.inward_px), 0.008);  // measured -0.0031 px
  EXPECT_LE(on.large, 2);                    // measured 0
  EXPECT_LE(on.small, off.small + 2);        // measured 2 and 2
  EXPECT_GT(off.relative, 0.0002);           // what it removes (measured +0.035 %)
  EXPECT_GE(off.large, 5);                   // measured 14
}

}  // namespace
}  // namespace mct
