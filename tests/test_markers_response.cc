// Per-camera response estimate (core/markers/response.h, issue 9 item 2): the tone curve of a
// camera, pooled over all its markers, recovered from synthetic views across blur, size and tilt;
// and the corners of the views linearised by it unbiased.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/response.h"
#include "tests/support/markers_synth.h"

namespace mct {
namespace {

struct View {
  cv::Mat image;
  test::SynthMarker marker;
};

// `n` seeded single-marker views (4X4_50, 64x64, noise 2): sides uniform in 12-30 px, tilts
// 0-50 deg, the camera's blur sigma and tone curve.
std::vector<View> Views(double gamma, double sigma, int n, uint64_t seed) {
  const int dict_id = *DictionaryIdFromName("4X4_50");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  test::SynthOptions so;
  so.width = so.height = 64;
  so.blur_sigma_px = sigma;
  so.gamma = gamma;
  std::vector<View> out;
  for (int v = 0; v < n; ++v) {
    View w;
    w.marker.id = static_cast<int>(u(rng) * 50);
    std::mt19937_64 quad_rng(rng());
    w.marker.corners = test::RandomMarkerQuad(
        quad_rng, Eigen::Vector2d(31.5 + u(rng), 31.5 + u(rng)), 12.0 + 18.0 * u(rng), 50.0);
    w.image = RenderSynthMarkers(dict_id, {w.marker}, so, seed * 1000 + v);
    out.push_back(std::move(w));
  }
  return out;
}

// Mean inward bias of the views' detected corners (px) and how many were found; each image
// linearised first by `lut` (ResponseLut8) unless empty, as `mctrack detect` does.
double Bias(const MarkerDetector& det, const std::vector<View>& views, const cv::Mat& lut,
            int* found) {
  std::vector<double> inward, errors;
  *found = 0;
  cv::Mat img;
  for (const View& v : views) {
    if (lut.empty())
      img = v.image;
    else
      cv::LUT(v.image, lut, img);
    const auto obs = det.Detect(img);
    if (obs.size() != 1 || obs[0].id != v.marker.id) continue;
    ++*found;
    test::AccumulateCornerErrors(v.marker.corners, obs[0].corners, &inward, &errors);
  }
  return test::SummariseCornerErrors(inward, errors).mean_inward_px;
}

TEST(MarkerResponse, OptionsCheck) {
  ResponseEstimateOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.min_gamma = 1.2;
  EXPECT_FALSE(o.Check(&why));
  EdgeLineOptions e;
  e.response_gamma = 0.1;
  EXPECT_FALSE(e.Check(&why));
  e.response_gamma = 1.0;
  e.response_lut.assign(256, 1.0f);
  EXPECT_FALSE(e.Check(&why));  // not increasing
}

// The estimate per camera (one cell = one camera's blur and curve, 60 views of 12-30 px markers
// at 0-50 deg) within 4 % of the true gamma (measured: within 2.7 %, the worst gamma 0.45 at sigma
// 1.2 px: 0.438; in linear light 0.988-1.002), and the corners of the images linearised by it
// within 0.03 px of those linearised by the true curve (measured: <= 0.024 px, the same cell).
// In linear light the estimate (0.988-1.002; applied, it moved the corners by up to 0.012 px) is
// within ResponseEstimateOptions::min_departure of 1: the response stays linear and the corners
// are the recorded ones.
TEST(MarkerResponse, RecoversTheCameraGammaAcrossBlur) {
  MarkerDetectorOptions o;
  o.dictionary = "4X4_50";
  auto plain = MarkerDetector::Create(o);
  ASSERT_TRUE(plain.ok());
  const auto bits = DictionaryBits(*DictionaryIdFromName("4X4_50"));
  int cells = 0;
  for (double gamma : {1.0, 1.8, 2.2, 0.45})
    for (double sigma : {0.5, 0.8, 1.2}) {
      const auto views = Views(gamma, sigma, 60, static_cast<uint64_t>(100 * gamma + 10 * sigma));
      ResponseEstimator est(ResponseEstimateOptions{}, bits);
      for (const View& v : views) est.Add(v.image, (*plain)->Detect(v.image));
      const ResponseEstimateSummary s = est.Estimate();
      int found = 0, found_lin = 0;
      const double before = Bias(**plain, views, cv::Mat(), &found);
      const double after = Bias(**plain, views, ResponseLut8(s.gamma), &found_lin);
      int found_true = 0;
      const double oracle = Bias(**plain, views, ResponseLut8(gamma), &found_true);
      std::printf(
          "gamma %.2f sigma %.1f: %d markers, estimate %.3f +- %.3f%s (%d samples, b at 1: %+.3f "
          "px)"
          ", bias %+.4f -> %+.4f px (true gamma: %+.4f; %d -> %d found)\n",
          gamma, sigma, s.markers, s.estimate, s.gamma_se, s.linear ? " linear" : "", s.samples,
          s.bias_linear_px, before, after, oracle, found, found_lin);
      const std::string what = "gamma " + std::to_string(gamma) + " sigma " + std::to_string(sigma);
      if (s.markers < 20) continue;  // aruco misses blurred small markers
      ++cells;
      ASSERT_TRUE(s.ok) << what << ": " << s.why;
      EXPECT_LE(std::abs(std::log(s.estimate / gamma)), std::log(1.04)) << what;
      EXPECT_EQ(s.linear, gamma == 1.0) << what;  // applied exactly where there is a curve
      EXPECT_GE(found_lin, found) << what;        // linearised, no marker is lost
      if (gamma == 1.0) {
        EXPECT_EQ(after, before) << what;  // linear: the recorded pixels, bit for bit
      } else {
        EXPECT_GE(std::abs(before), 0.15) << what;  // what is corrected
        EXPECT_LE(std::abs(after - oracle), 0.03) << what;
      }
    }
  EXPECT_GE(cells, 10);  // of 12: the test must measure, not skip
}

}  // namespace
}  // namespace mct
