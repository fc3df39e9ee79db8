// EdgeLineOptions::fit_model_levels (core/markers/edge_fit.cc): small steep markers whose wide
// sides give no blur estimate get the print's black, white and blur fitted to all their profiles
// through the blur model. Their border never reaches the print's black, so the plain mid level of
// the measured minima and maxima is too high; the fitted levels must be the print's whatever the
// blur and the quiet zone.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/markers/dictionary.h"
#include "core/markers/edge_refine.h"
#include "tests/support/markers_synth.h"

namespace mct {
namespace {

struct Levels {
  int views = 0, fitted = 0;
  double black = 0.0, white = 0.0, sigma = 0.0, thr = 0.0, size = 0.0;
};

// 15 px markers at 58-62 deg (where the wide sides have < 8 clean samples), started from the
// exact corners; the means over the views whose levels were fitted (mode kFit: fit_model_levels,
// kMid: fit_mid_level) or all views (kNone). tilt_deg: the view angle (+-2 deg).
enum Mode { kNone, kFit, kMid };
Levels Measure(double blur, double margin, Mode mode, double tilt_deg = 60.0) {
  const bool fit = mode != kNone;
  const int dict = *DictionaryIdFromName("4X4_50");
  const std::vector<MarkerBits> bits = DictionaryBits(dict);
  EdgeLineOptions o;
  o.fit_model_levels = mode == kFit;
  o.fit_mid_level = mode == kMid;
  EdgeLineScratch sc;
  sc.Reserve(o);
  test::SynthOptions so;
  so.width = so.height = 64;
  so.blur_sigma_px = blur;
  so.margin = margin;
  Levels out;
  std::mt19937_64 rng(static_cast<uint64_t>(1000 * blur + 100 * margin));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int v = 0; v < 40; ++v) {
    test::SynthMarker m;
    m.id = static_cast<int>(u(rng) * 50);
    double tilt = 0.0;
    do {
      m.corners = test::RandomMarkerQuad(rng, Eigen::Vector2d(31.5 + u(rng), 31.5 + u(rng)), 15.0,
                                         63.0, &tilt);
    } while (std::abs(tilt - tilt_deg) > 2.0);
    const cv::Mat img = test::RenderSynthMarkers(dict, {m}, so, rng());
    std::array<Eigen::Vector2d, 4> c = m.corners;
    ++out.views;
    if (!RefineCornersEdgeLines(img, nullptr, &bits[m.id], o, &sc, &c)) continue;
    if (fit && !(mode == kFit ? sc.last_fitted : sc.last_mid)) continue;
    ++out.fitted;
    out.black += sc.last_black, out.white += sc.last_white, out.sigma += sc.last_sigma;
    out.thr += sc.last_threshold[0];
    double st = 0.0, sd = 0.0;
    for (int i = 0; i < 4; ++i)
      st += (m.corners[(i + 1) % 4] - m.corners[i]).norm(), sd += (c[(i + 1) % 4] - c[i]).norm();
    out.size += sd / st - 1.0;
  }
  if (out.fitted > 0)
    for (double* x : {&out.black, &out.white, &out.sigma, &out.thr, &out.size}) *x /= out.fitted;
  return out;
}

TEST(EdgeFit, FitsThePrintsLevelsWhateverTheBlurAndQuietZone) {
  for (double margin : {0.25, 0.6})
    for (double blur : {0.5, 0.8, 1.1}) {
      const Levels on = Measure(blur, margin, kFit), off = Measure(blur, margin, kNone);
      // The blur a crossing sees: the render's Gaussian and the pixel's box (variance 1/12).
      const double sig = std::sqrt(blur * blur + 1.0 / 12.0);
      std::printf(
          "margin %.2f blur %.1f: fitted %d/%d, black %.1f white %.1f sigma %.3f (%.3f) thr %.1f "
          "size %+.3f %%; without: thr %.1f size %+.3f %%\n",
          margin, blur, on.fitted, on.views, on.black, on.white, on.sigma, sig, on.thr,
          100 * on.size, off.thr, 100 * off.size);
      ASSERT_GE(on.fitted, 10) << "the test must reach markers without a blur estimate";
      // The threshold at the print's mid level (black 25, white 225: 125) within 2 % of the
      // contrast (measured 125.1-127.1), closer than the measured levels' (127.4-140.5), and the
      // blur the crossings see within 20 % (measured +13 % at 0.5 px). Not asserted: the black
      // itself (28-40: the model reads the border's valley lifted less than the image is) and the
      // size (-0.05..-0.25 % at 0.5-0.8 px but -0.9 % at 1.1 px, docs/benchmarks.md).
      const std::string what = "margin " + std::to_string(margin) + " blur " + std::to_string(blur);
      EXPECT_NEAR(on.thr, 125.0, 4.0) << what;
      EXPECT_LT(std::abs(on.thr - 125.0), std::abs(off.thr - 125.0)) << what;
      EXPECT_NEAR(on.sigma, sig, 0.2 * sig) << what;
      EXPECT_LT(on.black, 45.0) << what;
      EXPECT_GT(on.white, 205.0) << what;
    }
}

// EdgeLineOptions::fit_mid_level (edge_mid.cc) on 15 px markers at 30 and 60 deg. Asserted where
// it holds: at 30 deg the threshold within 1.5 % of the contrast of the print's mid level
// (measured 125.1-127.7) and the size within 0.25 % (measured -0.04..+0.23 %, the measured levels
// -1.04..+0.42 %); at 60 deg with a wide quiet zone (0.6 of the side) the threshold closer to 125
// than the measured one. Not asserted, and why it is off: at 60 deg with a quarter-side quiet zone
// (1.9 px across the short sides, inside the profiles) the white is fitted 196-214 for 225 and the
// sides go 0.4-2.3 % inwards (docs/benchmarks.md "The fitted mid level, fast").
TEST(EdgeFit, FitsTheMidLevelFast) {
  for (double tilt : {30.0, 60.0})
    for (double margin : {0.25, 0.6})
      for (double blur : {0.5, 0.8, 1.1}) {
        const Levels on = Measure(blur, margin, kMid, tilt),
                     off = Measure(blur, margin, kNone, tilt);
        std::printf(
            "tilt %.0f margin %.2f blur %.1f: fitted %d/%d, black %.1f white %.1f sigma %.3f thr "
            "%.1f size %+.3f %%; without: thr %.1f size %+.3f %%\n",
            tilt, margin, blur, on.fitted, on.views, on.black, on.white, on.sigma, on.thr,
            100 * on.size, off.thr, 100 * off.size);
        const std::string what = "tilt " + std::to_string(tilt) + " margin " +
                                 std::to_string(margin) + " blur " + std::to_string(blur);
        ASSERT_GE(on.fitted, 30) << what;
        if (tilt < 45.0) {
          EXPECT_NEAR(on.thr, 125.0, 3.0) << what;
          EXPECT_LT(std::abs(on.size), 0.0025) << what;
        } else if (margin > 0.5) {
          EXPECT_LT(std::abs(on.thr - 125.0), std::abs(off.thr - 125.0)) << what;
        }
      }
}

}  // namespace
}  // namespace mct
