// IPPE for one square marker. Corners are undistorted to normalised coordinates (z = 1), so
// solvePnPGeneric runs with K = I and no distortion; errors are then measured in pixels through
// the full camera model. ambiguity_ratio = (rms[1] + eps) / (rms[0] + eps), eps = 1e-3 px.
#include "core/markers/ippe.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/geometry/calibration.h"

namespace mct {
namespace {

// Keeps noise-free inputs (rms ~ 1e-12) from giving 0/0 or astronomically large ratios.
constexpr double kRatioEpsPx = 1e-3;
// Ratio reported when IPPE returns a single solution (unambiguous by construction).
constexpr double kSingleSolutionRatio = 1e6;

double ReprojectionRms(const Camera& camera, const Rigid3d& camera_from_marker,
                       const std::array<Eigen::Vector3d, 4>& object,
                       const std::array<Eigen::Vector2d, 4>& corners) {
  double sum = 0.0;
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector2d uv;
    if (!Project(camera, camera_from_marker * object[i], &uv))
      return std::numeric_limits<double>::infinity();
    sum += (uv - corners[i]).squaredNorm();
  }
  return std::sqrt(sum / 4.0);
}

// Twice the signed area of the quad relative to its squared perimeter: ~0 for collinear or
// coincident corners, where IPPE's homography is undefined.
bool IsDegenerate(const std::array<Eigen::Vector2d, 4>& q) {
  double area2 = 0.0, perimeter = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = q[i];
    const Eigen::Vector2d& b = q[(i + 1) % 4];
    area2 += a.x() * b.y() - a.y() * b.x();
    perimeter += (b - a).norm();
  }
  if (!(perimeter > 0.0) || !std::isfinite(area2)) return true;
  return std::abs(area2) / (perimeter * perimeter) < 1e-4;
}

}  // namespace

std::optional<MarkerPoseHypotheses> SolveMarkerPose(const Camera& camera,
                                                    const std::array<Eigen::Vector2d, 4>& corners,
                                                    double side) {
  if (!(side > 0.0)) return std::nullopt;
  std::array<Eigen::Vector2d, 4> normalised;
  for (int i = 0; i < 4; ++i)
    if (!Unproject(camera, corners[i], &normalised[i])) return std::nullopt;
  if (IsDegenerate(normalised)) return std::nullopt;

  const std::array<Eigen::Vector3d, 4> object = MarkerCorners(side);
  // Doubles throughout: OpenCV 4.6 works (and reports errors) in float for float inputs. The
  // inputs are headers over stack arrays and the candidates a fixed array: the only heap use
  // left is OpenCV's own, inside solvePnPGeneric (docs/daemon.md, "heap use per frame").
  double object_xyz[4][3], image_xy[4][2];
  for (int i = 0; i < 4; ++i) {
    for (int a = 0; a < 3; ++a) object_xyz[i][a] = object[i][a];
    for (int a = 0; a < 2; ++a) image_xy[i][a] = normalised[i][a];
  }
  const cv::Mat object_points(4, 1, CV_64FC3, object_xyz);
  const cv::Mat image_points(4, 1, CV_64FC2, image_xy);
  std::vector<cv::Mat> rvecs, tvecs;
  int n = 0;
  try {
    n = cv::solvePnPGeneric(object_points, image_points, cv::Matx33d::eye(), cv::noArray(), rvecs,
                            tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }

  struct Candidate {
    Rigid3d pose;
    double rms;
  };
  std::array<Candidate, 2> candidates;
  int num_candidates = 0;
  const auto element = [](const cv::Mat& m, int i) {
    return m.depth() == CV_64F ? m.at<double>(i) : static_cast<double>(m.at<float>(i));
  };
  for (int k = 0; k < std::min<int>(n, 2); ++k) {
    const cv::Mat& r = rvecs[k];
    const cv::Mat& t = tvecs[k];
    if (r.total() != 3 || t.total() != 3) continue;
    const Eigen::Vector3d aa(element(r, 0), element(r, 1), element(r, 2));
    const Eigen::Vector3d tr(element(t, 0), element(t, 1), element(t, 2));
    if (!aa.allFinite() || !tr.allFinite()) continue;
    const Rigid3d pose = Rigid3d::FromAngleAxis(aa, tr);
    const double rms = ReprojectionRms(camera, pose, object, corners);
    if (std::isfinite(rms)) candidates[num_candidates++] = {pose, rms};
  }
  if (num_candidates == 0) return std::nullopt;
  if (num_candidates == 2 && candidates[1].rms < candidates[0].rms)  // a stable sort of two
    std::swap(candidates[0], candidates[1]);

  MarkerPoseHypotheses out;
  out.num_solutions = num_candidates;
  for (int k = 0; k < 2; ++k) {
    const Candidate& c = candidates[std::min<int>(k, out.num_solutions - 1)];
    out.camera_from_marker[k] = c.pose;
    out.rms_px[k] = c.rms;
  }
  out.ambiguity_ratio = out.num_solutions == 2
                            ? (out.rms_px[1] + kRatioEpsPx) / (out.rms_px[0] + kRatioEpsPx)
                            : kSingleSolutionRatio;
  return out;
}

}  // namespace mct
