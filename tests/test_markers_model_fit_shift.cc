// How far the model fit may move a corner (MarkerModelFitOptions::max_shift_px and
// small_module_*): on modules narrower than small_module_px the edge-line start can sit more than
// a pixel inside the marker (most of those markers rescued ones), and the fit from it must be
// kept, not declined for moving further than on wide modules.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/model_fit.h"
#include "tests/support/markers_synth.h"

namespace mct {
namespace {

struct WorstCorners {
  int markers = 0;
  int over_1px = 0;  // markers whose worst corner is more than 1 px from the truth
  double worst_px = 0.0;
};

// Every 4th of 120 frame sets of the paper replica at 1.3 m through a webcam's chain (Bayer
// demosaic, gamma 2.2 not linearised, JPEG 80, blur 1.2 px; bench/bench_imaging's "webcam"),
// detected with the offline defaults (rescue, the model fit with the PSF's shape and elongation).
WorstCorners Measure(double small_module_max_shift_px) {
  auto scene = sim::MakePreset("paper-r1.3", 1);
  EXPECT_TRUE(scene.ok());
  if (!scene.ok()) return {};
  scene->num_frames = 120;
  sim::RenderOptions& r = scene->render;
  r.bayer = true, r.gamma = 2.2, r.jpeg_quality = 80, r.blur_sigma_px = 1.2;
  const sim::Renderer renderer(*scene);
  MarkerDetectorOptions o;
  o.dictionary = scene->dictionary;
  o.rescue_rejected = true;
  o.model_fit = true;
  o.model.psf_shape = o.model.psf_oriented = true;
  o.model.small_module_max_shift_px = small_module_max_shift_px;
  auto det = MarkerDetector::Create(o);
  EXPECT_TRUE(det.ok());
  if (!det.ok()) return {};
  WorstCorners w;
  for (int f = 0; f < scene->num_frames; f += 4)
    for (size_t c = 0; c < scene->cameras.size(); ++c) {
      const sim::RenderedView view = renderer.Render(static_cast<int>(c), f);
      for (const MarkerObservation& ob : (*det)->Detect(view.image, &scene->cameras[c].camera))
        for (size_t v = 0; v < view.visible.size(); ++v) {
          if (view.visible[v].id != ob.id) continue;
          double worst = 0.0;
          for (int i = 0; i < 4; ++i)
            worst = std::max(worst, (ob.corners[i] - view.visible[v].corners[i]).norm());
          ++w.markers;
          w.over_1px += worst > 1.0;
          w.worst_px = std::max(w.worst_px, worst);
        }
    }
  return w;
}

TEST(MarkerModelFitShift, SmallModulesKeepTheFitsCornersUnderAWebcamChain) {
  const MarkerModelFitOptions defaults;
  const WorstCorners def = Measure(defaults.small_module_max_shift_px);
  const WorstCorners old = Measure(defaults.max_shift_px);
  std::printf(
      "webcam chain, %d markers: small_module_max_shift_px %.1f: %d over 1 px, worst %.2f px; "
      "%.1f (max_shift_px): %d, worst %.2f px\n",
      def.markers, defaults.small_module_max_shift_px, def.over_1px, def.worst_px,
      defaults.max_shift_px, old.over_1px, old.worst_px);
  ASSERT_GT(def.markers, 50);
  // Measured 2026-12-25 (84 markers): 0 over 1 px, worst 0.38 px (max_iterations 30: 1, 1.01 px,
  // a fit still moving at the limit); with 1.5 px 7 over 1 px (edge-line corners 1.0-1.6 px
  // inside, the fits from them declined for moving that far), worst 1.60 px.
  EXPECT_LE(def.over_1px, 2);
  EXPECT_LT(def.worst_px, 1.3);
  EXPECT_GE(old.over_1px, def.over_1px + 4);  // the case this guards is present in these frames
}

// The rule itself on one synthetic marker: its fit started with every corner 2 px inside (as the
// webcam chain's edge lines were) reaches the truth; on 2.7 px modules that move is kept, on 6 px
// modules it is declined (corners unchanged) unless max_shift_px allows it.
TEST(MarkerModelFitShift, AFitMayMoveFurtherOnlyOnSmallModules) {
  const int dict = cv::aruco::DICT_4X4_50;
  const std::vector<MarkerBits> bits = DictionaryBits(dict);
  for (const double side : {16.0, 36.0}) {
    test::SynthMarker m;
    m.id = 3;
    const Eigen::Vector2d centre(48.3, 47.6);
    const double h = side / 2;
    m.corners = {centre + Eigen::Vector2d(-h, -h), centre + Eigen::Vector2d(h, -h + 0.7),
                 centre + Eigen::Vector2d(h - 0.4, h), centre + Eigen::Vector2d(-h, h - 0.3)};
    const cv::Mat image = test::RenderSynthMarkers(dict, {m}, test::SynthOptions{}, 7);
    std::array<Eigen::Vector2d, 4> start = m.corners;
    for (auto& c : start) c += 2.0 * (centre - c).normalized();
    auto fit = [&](const MarkerModelFitOptions& o, std::array<Eigen::Vector2d, 4>* corners) {
      MarkerModelFitScratch scratch;
      *corners = start;
      return FitMarkerModel(image, nullptr, bits[m.id], nullptr, o, &scratch, corners);
    };
    auto worst = [&](const std::array<Eigen::Vector2d, 4>& c) {
      double w = 0.0;
      for (int i = 0; i < 4; ++i) w = std::max(w, (c[i] - m.corners[i]).norm());
      return w;
    };
    const MarkerModelFitOptions defaults;
    MarkerModelFitOptions wide = defaults;
    wide.max_shift_px = wide.small_module_max_shift_px;
    std::array<Eigen::Vector2d, 4> by_default, allowed;
    const bool kept = fit(defaults, &by_default), converged = fit(wide, &allowed);
    std::printf("side %.0f px (modules %.1f px): kept %d, worst %.3f px; allowed: %d, %.3f px\n",
                side, side / 6, kept, worst(by_default), converged, worst(allowed));
    ASSERT_TRUE(converged) << side;
    EXPECT_LT(worst(allowed), 0.2) << side;  // the fit from 2 px inside finds the marker
    if (side / 6 < defaults.small_module_px) {
      EXPECT_TRUE(kept) << side;
      EXPECT_LT(worst(by_default), 0.2) << side;
    } else {
      EXPECT_FALSE(kept) << side;
      EXPECT_EQ(by_default, start) << side;  // declined: the start is left as it was
    }
  }
}

}  // namespace
}  // namespace mct
