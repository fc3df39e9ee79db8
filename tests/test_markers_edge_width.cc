// The focus figure of `mctrack snapshot` (core/markers/edge_width.h): a square's edge blurred by
// a Gaussian of sigma s has a 10-90 % width of 2.563 s; a sharper image gives a smaller figure.
#include "core/markers/edge_width.h"

#include "core/markers/edge_model.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace mct {
namespace {

// A black square (side 60 px, rotated 20 deg) on white, blurred by sigma (0: sharp, but the
// anti-aliased polygon edge of fillConvexPoly is ~1 px wide).
cv::Mat Square(double sigma, std::array<Eigen::Vector2d, 4>* corners, bool inverted = false) {
  cv::Mat img(200, 200, CV_8UC1, cv::Scalar(inverted ? 30 : 230));
  const double a = 20.0 * M_PI / 180.0;
  std::vector<cv::Point> poly;
  for (int i = 0; i < 4; ++i) {
    const double t = a + i * M_PI / 2;
    const Eigen::Vector2d p(100 + 42.43 * std::cos(t), 100 + 42.43 * std::sin(t));
    (*corners)[i] = p;
    poly.emplace_back(static_cast<int>(std::lround(p.x() * 16)),
                      static_cast<int>(std::lround(p.y() * 16)));
  }
  cv::fillConvexPoly(img, poly, cv::Scalar(inverted ? 230 : 30), cv::LINE_AA, 4);
  if (sigma > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), sigma);
  return img;
}

TEST(EdgeWidth, GaussianBlurGivesItsWidth) {
  for (double sigma : {1.0, 1.5, 2.5}) {
    std::array<Eigen::Vector2d, 4> c;
    const cv::Mat img = Square(sigma, &c);
    const EdgeWidth w = MarkerEdgeWidth(img, c);
    EXPECT_GE(w.profiles, 15) << sigma;
    // The anti-aliased edge adds ~0.3 px of its own (in quadrature).
    EXPECT_NEAR(w.width_px, 2.563 * sigma, 0.15 * 2.563 * sigma + 0.2) << sigma;
  }
  std::array<Eigen::Vector2d, 4> c;
  EXPECT_LT(MarkerEdgeWidth(Square(0.0, &c), c).width_px,
            MarkerEdgeWidth(Square(1.0, &c), c).width_px);
}

TEST(EdgeWidth, InvertedAndUnmeasurable) {
  std::array<Eigen::Vector2d, 4> c;
  const EdgeWidth inv = MarkerEdgeWidth(Square(1.5, &c, true), c);
  EXPECT_NEAR(inv.width_px, 2.563 * 1.5, 0.6);
  const cv::Mat flat(200, 200, CV_8UC1, cv::Scalar(128));
  const EdgeWidth none = MarkerEdgeWidth(flat, c);
  EXPECT_EQ(none.profiles, 0);
  EXPECT_TRUE(std::isnan(none.width_px));
}

}  // namespace
}  // namespace mct

namespace mct {
namespace {

// The blur model's quiet zones beyond the adjacent sides (edge_model.cc, ModelProfile's adj):
// a profile across the right side of a black square 1 px below its top corner, in an image
// rendered at 8x and blurred before the area resize, at pixel centres (bilinear interpolation
// between them lifts such a valley by another 5-10 grey, which the model does not include). With
// the top side's margin the model matches the image; without it the border is too dark.
TEST(EdgeModel, AdjacentQuietZoneNearACorner) {
  const int ss = 8;
  const double sigma = 0.8, dark = 30, bright = 230;
  cv::Mat big(160 * ss, 160 * ss, CV_8UC1, cv::Scalar(bright)), img;
  big(cv::Rect(50 * ss, 50 * ss, 40 * ss, 40 * ss)).setTo(dark);
  cv::GaussianBlur(big, big, cv::Size(0, 0), sigma * ss);
  cv::resize(big, img, cv::Size(160, 160), 0, 0, cv::INTER_AREA);
  // Pixel centres at integers: the square covers [49.5, 89.5]; the area filter adds 1/12 px^2.
  const std::array<Eigen::Vector2d, 4> quad = {
      Eigen::Vector2d(49.5, 49.5), {89.5, 49.5}, {89.5, 89.5}, {49.5, 89.5}};
  const double sig = std::sqrt(sigma * sigma + 1.0 / 12.0);
  for (double t : {0.5, 1.5}) {
    EdgeSample e;
    e.side = 1;
    e.base = Eigen::Vector2d(89.5, 49.5 + t);
    e.normal = Eigen::Vector2d(1.0, 0.0);
    double adj[4], slope;
    edge_internal::AdjacentMargins(quad, e, adj);
    double with = 0.0, without = 0.0;
    for (double s = -2.5; s <= 2.5; s += 1.0) {  // pixel centres: no interpolation
      const double v = edge_internal::BilinearAt(img, 89.5 + s, 49.5 + t);
      const auto grey = [&](double f) { return dark + (bright - dark) * f; };
      with = std::max(
          with, std::abs(grey(edge_internal::ModelProfile(nullptr, 0, sig, s, &slope, adj)) - v));
      without = std::max(
          without, std::abs(grey(edge_internal::ModelProfile(nullptr, 0, sig, s, &slope)) - v));
    }
    EXPECT_LT(with, 2.5) << "t " << t;
    EXPECT_GT(without, 5.0) << "t " << t;  // 0.5 px: 56 grey, 1.5 px: 8 grey
  }
}

}  // namespace
}  // namespace mct
