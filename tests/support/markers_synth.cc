// Synthetic marker rendering; see markers_synth.h. Output pixel x covers [x - 0.5, x + 0.5], so a
// supersampled coordinate X maps to x = (X + 0.5) / k - 0.5 under INTER_AREA by an integer k.
#include "tests/support/markers_synth.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "core/markers/dictionary.h"

namespace mct::test {

cv::Mat RenderSynthMarkers(int dictionary_id, const std::vector<SynthMarker>& markers,
                           const SynthOptions& o, uint64_t seed) {
  const int k = o.supersample;
  cv::Mat hi(o.height * k, o.width * k, CV_32F, cv::Scalar(o.background));
  const cv::Ptr<cv::aruco::Dictionary> dict = GetDictionary(dictionary_id);
  const int modules = dict->markerSize + 2;
  const int side = modules * 40;  // bitmap pixels: sharp relative to the 8x image
  const int m0 = static_cast<int>(std::lround(o.margin * side));
  for (const SynthMarker& m : markers) {
    cv::Mat bitmap;
    cv::aruco::drawMarker(dict, m.id, side, bitmap, 1);
    const int print_black = o.inverted ? o.white : o.black;
    const int print_white = o.inverted ? o.black : o.white;
    cv::Mat canvas(side + 2 * m0, side + 2 * m0, CV_32F, cv::Scalar(print_white));
    cv::Mat levels;
    bitmap.convertTo(levels, CV_32F, (print_white - print_black) / 255.0, print_black);
    levels.copyTo(canvas(cv::Rect(m0, m0, side, side)));
    const double lo = m0 - 0.5, hi_edge = m0 + side - 0.5;
    const std::array<cv::Point2f, 4> src = {cv::Point2f(lo, lo), cv::Point2f(hi_edge, lo),
                                            cv::Point2f(hi_edge, hi_edge),
                                            cv::Point2f(lo, hi_edge)};
    std::array<cv::Point2f, 4> dst;
    for (int i = 0; i < 4; ++i)
      dst[i] = cv::Point2f(k * (m.corners[i].x() + 0.5) - 0.5, k * (m.corners[i].y() + 0.5) - 0.5);
    const cv::Mat H = cv::getPerspectiveTransform(src.data(), dst.data());
    cv::warpPerspective(canvas, hi, H, hi.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }
  cv::Mat low;
  cv::resize(hi, low, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  if (o.blur_sigma_px > 0.0) cv::GaussianBlur(low, low, cv::Size(0, 0), o.blur_sigma_px);
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(o.noise_sigma));
  if (o.noise_sigma > 0.0)
    for (auto it = low.begin<float>(); it != low.end<float>(); ++it) *it += noise(rng);
  if (o.gamma != 1.0)
    for (auto it = low.begin<float>(); it != low.end<float>(); ++it)
      *it =
          static_cast<float>(255.0 * std::pow(std::clamp(*it / 255.0f, 0.0f, 1.0f), 1.0 / o.gamma));
  cv::Mat out;
  low.convertTo(out, CV_8U);
  return out;
}

std::array<Eigen::Vector2d, 4> MarkerQuadAtTilt(std::mt19937_64& rng, const Eigen::Vector2d& centre,
                                                double side_px, double tilt_deg) {
  double tilt = 0.0;
  std::array<Eigen::Vector2d, 4> q;
  do {
    q = RandomMarkerQuad(rng, centre, side_px, tilt_deg + 1.0, &tilt);
  } while (std::abs(tilt - tilt_deg) > 3.0);
  return q;
}

std::array<Eigen::Vector2d, 4> RandomMarkerQuad(std::mt19937_64& rng, const Eigen::Vector2d& centre,
                                                double side_px, double max_tilt_deg,
                                                double* view_angle_deg) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double tilt = max_tilt_deg * M_PI / 180.0 * std::sqrt(u(rng));
  const double axis_angle = 2.0 * M_PI * u(rng);
  const double spin = 2.0 * M_PI * u(rng);
  const Eigen::Vector3d axis(std::cos(axis_angle), std::sin(axis_angle), 0.0);
  // camera_from_marker: face the camera (pi about x), tilt, spin about the marker normal.
  const Eigen::Matrix3d R =
      (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
       Eigen::AngleAxisd(spin, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  const double f = 300.0, z = f / side_px;  // unit square; moderate perspective
  const std::array<Eigen::Vector2d, 4> obj = {Eigen::Vector2d(-0.5, 0.5), Eigen::Vector2d(0.5, 0.5),
                                              Eigen::Vector2d(0.5, -0.5),
                                              Eigen::Vector2d(-0.5, -0.5)};
  std::array<Eigen::Vector2d, 4> uv;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p =
        R * Eigen::Vector3d(obj[i].x(), obj[i].y(), 0.0) + Eigen::Vector3d(0, 0, z);
    uv[i] = centre + f * Eigen::Vector2d(p.x() / p.z(), p.y() / p.z());
  }
  if (view_angle_deg) *view_angle_deg = tilt * 180.0 / M_PI;
  return uv;
}

void AccumulateCornerErrors(const std::array<Eigen::Vector2d, 4>& truth,
                            const std::array<Eigen::Vector2d, 4>& detected,
                            std::vector<double>* inward, std::vector<double>* errors) {
  // Diagonal crossing c0 + a (c2 - c0) = c1 + b (c3 - c1).
  Eigen::Matrix2d A;
  A.col(0) = truth[2] - truth[0];
  A.col(1) = truth[1] - truth[3];
  const Eigen::Vector2d ab = A.colPivHouseholderQr().solve(truth[1] - truth[0]);
  const Eigen::Vector2d centre = truth[0] + ab.x() * (truth[2] - truth[0]);
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e = detected[i] - truth[i];
    inward->push_back(e.dot((centre - truth[i]).normalized()));
    errors->push_back(e.norm());
  }
}

CornerErrorStats SummariseCornerErrors(const std::vector<double>& inward,
                                       std::vector<double> errors) {
  CornerErrorStats s;
  if (errors.empty()) return s;
  s.markers = static_cast<int>(errors.size() / 4);
  double sum = 0.0, sq = 0.0;
  for (double v : inward) sum += v;
  for (double v : errors) sq += v * v;
  s.mean_inward_px = sum / inward.size();
  s.rms_px = std::sqrt(sq / errors.size());
  std::sort(errors.begin(), errors.end());
  s.p95_px = errors[std::min(errors.size() - 1, static_cast<size_t>(0.95 * errors.size()))];
  return s;
}

}  // namespace mct::test
