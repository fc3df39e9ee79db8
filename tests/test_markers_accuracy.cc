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

}  // namespace
}  // namespace mct
