// The simulator's imaging chain (capture/sim/imaging.h): PSF kernels, tone curve, CFA, JPEG and
// vignetting behave as their physics says, so the sweep benchmark (bench/bench_imaging.cc)
// measures the detector and not an artefact of the chain.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/sim/imaging.h"
#include "capture/sim/renderer.h"

namespace mct::sim {
namespace {

// Second moments of a kernel about its centre.
void Moments(const cv::Mat& k, double* sum, double* xx, double* yy, double* xy) {
  const double c = 0.5 * (k.cols - 1);
  *sum = *xx = *yy = *xy = 0;
  for (int y = 0; y < k.rows; ++y)
    for (int x = 0; x < k.cols; ++x) {
      const double w = k.at<float>(y, x);
      *sum += w, *xx += w * (x - c) * (x - c), *yy += w * (y - c) * (y - c);
      *xy += w * (x - c) * (y - c);
    }
}

TEST(SimImaging, KernelsAreNormalisedCentredAndOfTheirSize) {
  for (double r : {1.5, 3.0, 5.0}) {  // (smaller discs are nearly one pixel: no moment test)
    const cv::Mat k = DiscKernel(r);
    double s, xx, yy, xy;
    Moments(k, &s, &xx, &yy, &xy);
    EXPECT_NEAR(s, 1.0, 1e-5);
    // A uniform disc of radius r: E[x^2] = r^2 / 4; the pixel area adds 1/12.
    EXPECT_NEAR(xx, r * r / 4 + 1.0 / 12, 0.03 * r * r) << r;
    EXPECT_NEAR(xx, yy, 1e-4);
    cv::Mat flipped;
    cv::flip(k, flipped, -1);
    EXPECT_LT(cv::norm(k, flipped, cv::NORM_INF), 1e-6);  // centrosymmetric: no edge shift
  }
  for (double len : {1.0, 3.0, 6.0}) {
    const cv::Mat k = MotionKernel(len, 30.0);
    double s, xx, yy, xy;
    Moments(k, &s, &xx, &yy, &xy);
    EXPECT_NEAR(s, 1.0, 1e-5);
    // Variance along the path L^2 / 12 (+ the bilinear splat's), none across it.
    const double a = 30.0 * M_PI / 180.0;
    const double along = xx * std::cos(a) * std::cos(a) + yy * std::sin(a) * std::sin(a) +
                         2 * xy * std::sin(a) * std::cos(a);
    const double across = xx * std::sin(a) * std::sin(a) + yy * std::cos(a) * std::cos(a) -
                          2 * xy * std::sin(a) * std::cos(a);
    EXPECT_NEAR(along, len * len / 12, 0.2) << len;
    EXPECT_LT(across, 0.2) << len;
  }
  EXPECT_EQ(DiscKernel(0.0).total(), 1u);
  EXPECT_EQ(MotionKernel(0.0, 10.0).total(), 1u);
}

TEST(SimImaging, ToneCurveIsMonotoneAndIdentityByDefault) {
  for (double x = 0; x <= 255; x += 0.5) EXPECT_DOUBLE_EQ(ToneCurve(x, 1.0, 0.0), x);
  EXPECT_NEAR(ToneCurve(0.5 * 255, 2.2, 0.0), 255 * std::pow(0.5, 1 / 2.2), 1e-9);
  double prev = -1;
  for (double x = 0; x <= 255; x += 0.5) {
    const double y = ToneCurve(x, 2.2, 0.3);
    EXPECT_GT(y, prev);
    EXPECT_LE(y, 255.0);
    prev = y;
  }
  EXPECT_NEAR(ToneCurve(100, 2.2, 0.3), ToneCurve(100, 2.2, 0.0), 1e-9);  // below the knee
}

cv::Mat Flat(float level) { return cv::Mat(64, 96, CV_32F, cv::Scalar(level)); }

TEST(SimImaging, FlatFieldsKeepTheirLevel) {
  RenderOptions o;
  o.noise_sigma = 0.0;
  o.bayer = true;  // white balance undoes the raw gains
  cv::Mat out = ApplyImagingChain(Flat(140), o, 1);
  EXPECT_NEAR(cv::mean(out(cv::Rect(4, 4, 88, 56)))[0], 140, 1.0);
  o.bayer = false;
  o.jpeg_quality = 80;
  out = ApplyImagingChain(Flat(140), o, 1);
  EXPECT_NEAR(cv::mean(out)[0], 140, 1.0);
  o.jpeg_quality = 0;
  o.sharpen = 1.0;  // a flat field stays flat
  out = ApplyImagingChain(Flat(140), o, 1);
  EXPECT_NEAR(cv::mean(out)[0], 140, 0.5);
  o.sharpen = 0.0;
  o.vignetting = 0.5;  // the corners lose half the light, the centre none
  out = ApplyImagingChain(Flat(200), o, 1);
  EXPECT_NEAR(out.at<uint8_t>(0, 0), 100, 1);
  EXPECT_NEAR(out.at<uint8_t>(32, 48), 200, 1);
  o.vignetting = 0.0;
  o.noise_sigma = 3.0;
  cv::Scalar mean, sd;
  cv::meanStdDev(ApplyImagingChain(Flat(128), o, 7), mean, sd);
  EXPECT_NEAR(sd[0], 3.0, 0.2);
  EXPECT_NEAR(mean[0], 128, 0.2);
}

// Sub-pixel position of the 50 % crossing between the levels far left and far right of row r.
double Crossing(const cv::Mat& img, int r) {
  const double lo = img.at<uint8_t>(r, 2), hi = img.at<uint8_t>(r, img.cols - 3);
  const double mid = 0.5 * (lo + hi);
  for (int c = 1; c < img.cols; ++c) {
    const double a = img.at<uint8_t>(r, c - 1), b = img.at<uint8_t>(r, c);
    if (a < mid && b >= mid) return c - 1 + (mid - a) / (b - a);
  }
  return NAN;
}

// A vertical step at x = 48 (dark 25 | bright 225). Symmetric PSFs and the CFA keep the 50 %
// crossing on the edge; a tone curve with gamma > 1 moves it into the dark side (the marker
// looks smaller): the bias that the detector must not inherit (issue 9 item 2).
TEST(SimImaging, SymmetricStepsStayPutAndGammaMovesTheCrossingIntoTheDark) {
  cv::Mat step = Flat(225);
  step(cv::Rect(0, 0, 48, 64)).setTo(25);
  RenderOptions o;
  o.noise_sigma = 0.0;
  o.blur_sigma_px = 1.0;
  const double edge = 47.5;  // pixel centres at integers: the step lies between 47 and 48
  EXPECT_NEAR(Crossing(ApplyImagingChain(step, o, 1), 32), edge, 0.03);
  o.defocus_radius_px = 1.5;
  o.motion_blur_px = 2.0;
  EXPECT_NEAR(Crossing(ApplyImagingChain(step, o, 1), 32), edge, 0.03);
  o.bayer = true;
  EXPECT_NEAR(Crossing(ApplyImagingChain(step, o, 1), 32), edge, 0.1);
  // The unsharp mask keeps a symmetric step's crossing and overshoots beside it.
  o = RenderOptions();
  o.noise_sigma = 0.0;
  o.blur_sigma_px = 1.0;
  o.sharpen = 1.0;
  const cv::Mat sharp = ApplyImagingChain(step, o, 1);
  EXPECT_NEAR(Crossing(sharp, 32), edge, 0.03);
  EXPECT_LT(sharp.at<uint8_t>(32, 46), 25);   // darker than the print's 25 just inside
  EXPECT_GT(sharp.at<uint8_t>(32, 49), 225);  // brighter than its 225 just outside
  o = RenderOptions();
  o.noise_sigma = 0.0;
  o.blur_sigma_px = 1.0;
  o.gamma = 2.2;
  EXPECT_LT(Crossing(ApplyImagingChain(step, o, 1), 32), edge - 0.2);
}

// The JPEG step quantises 8x8 DCT blocks: quality 100 is nearly lossless, 80 rings at a step but
// keeps a block's mean (its DC is quantised to at most 8 / 8 grey levels at q 80), 20 is coarse.
TEST(SimImaging, JpegQuantisesBlocksLikeBaselineJpeg) {
  cv::Mat step = Flat(225);
  step(cv::Rect(0, 0, 45, 64)).setTo(25);
  cv::Mat img8;
  step.convertTo(img8, CV_8U);
  RenderOptions o;
  o.noise_sigma = 0.0;
  o.blur_sigma_px = 0.0;
  double err[3];
  int k = 0;
  for (int q : {100, 80, 20}) {
    o.jpeg_quality = q;
    const cv::Mat out = ApplyImagingChain(step, o, 1);
    ASSERT_EQ(out.size(), img8.size());
    err[k++] = cv::norm(out, img8, cv::NORM_INF);
    EXPECT_NEAR(cv::mean(out)[0], cv::mean(img8)[0], 2.0) << q;
  }
  EXPECT_LE(err[0], 2.0);
  EXPECT_GE(err[1], 2.0);  // ringing next to the step
  EXPECT_GT(err[2], err[1]);
}

// Against libjpeg itself (through OpenCV's imgcodecs, which the tests may link): a textured,
// blurred image round-tripped at quality 80 differs from libjpeg's by well under a grey level
// on average (the codecs' integer DCT rounds differently; the quantisation is the same).
TEST(SimImaging, JpegStepMatchesLibjpeg) {
  cv::Mat radiance(96, 128, CV_32F);
  cv::RNG rng(3);
  rng.fill(radiance, cv::RNG::UNIFORM, 25.0, 225.0);
  cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), 1.5);
  radiance(cv::Rect(30, 20, 50, 40)).setTo(25);  // a marker-like dark square
  RenderOptions o;
  o.noise_sigma = 0.0;
  o.blur_sigma_px = 0.8;
  const cv::Mat plain = ApplyImagingChain(radiance, o, 1);
  o.jpeg_quality = 80;
  const cv::Mat ours = ApplyImagingChain(radiance, o, 1);
  std::vector<uint8_t> buf;
  ASSERT_TRUE(cv::imencode(".jpg", plain, buf, {cv::IMWRITE_JPEG_QUALITY, 80}));
  const cv::Mat theirs = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
  const double loss = cv::norm(plain, theirs, cv::NORM_L1) / plain.total();
  const double diff = cv::norm(ours, theirs, cv::NORM_L1) / plain.total();
  EXPECT_GT(loss, 0.5);          // JPEG 80 does lose something here
  EXPECT_LT(diff, 0.25 * loss);  // and ours loses the same
}

// The default options keep the renderer's original 8-bit path (every earlier image unchanged);
// any imaging option switches to the float chain.
TEST(SimImaging, DefaultsKeepTheFastPath) {
  RenderOptions o;
  EXPECT_TRUE(DefaultImagingChain(o));
  o.gamma = 1.8;
  EXPECT_FALSE(DefaultImagingChain(o));
  o = RenderOptions();
  o.jpeg_quality = 90;
  EXPECT_FALSE(DefaultImagingChain(o));
  o = RenderOptions();
  o.sharpen = 0.5;
  EXPECT_FALSE(DefaultImagingChain(o));
  std::string why;
  o.shoulder = 0.6;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("shoulder"), std::string::npos);
}

}  // namespace
}  // namespace mct::sim
