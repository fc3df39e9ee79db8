// IPPE for one square marker. Corners are undistorted to normalised coordinates (z = 1), so
// solvePnPGeneric runs with K = I and no distortion; errors are then measured in pixels through
// the full camera model. ambiguity_ratio = (rms[1] + eps) / (rms[0] + eps), eps = 1e-3 px.
#include "core/markers/ippe.h"

#include <algorithm>
#include <cmath>
#include <limits>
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
  // Doubles throughout: OpenCV 4.6 works (and reports errors) in float for float inputs.
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  for (int i = 0; i < 4; ++i) {
    object_points.emplace_back(object[i].x(), object[i].y(), object[i].z());
    image_points.emplace_back(normalised[i].x(), normalised[i].y());
  }
  std::vector<cv::Mat> rvecs, tvecs;
  int n = 0;
  try {
    n = cv::solvePnPGeneric(object_points, image_points, cv::Mat::eye(3, 3, CV_64F), cv::noArray(),
                            rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }

  struct Candidate {
    Rigid3d pose;
    double rms;
  };
  std::vector<Candidate> candidates;
  for (int k = 0; k < std::min<int>(n, 2); ++k) {
    cv::Mat r, t;
    rvecs[k].convertTo(r, CV_64F);
    tvecs[k].convertTo(t, CV_64F);
    const Eigen::Vector3d aa(r.at<double>(0), r.at<double>(1), r.at<double>(2));
    const Eigen::Vector3d tr(t.at<double>(0), t.at<double>(1), t.at<double>(2));
    if (!aa.allFinite() || !tr.allFinite()) continue;
    const Rigid3d pose = Rigid3d::FromAngleAxis(aa, tr);
    const double rms = ReprojectionRms(camera, pose, object, corners);
    if (std::isfinite(rms)) candidates.push_back({pose, rms});
  }
  if (candidates.empty()) return std::nullopt;
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.rms < b.rms; });

  MarkerPoseHypotheses out;
  out.num_solutions = static_cast<int>(candidates.size());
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
