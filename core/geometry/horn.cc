// Absolute orientation through Eigen::umeyama (the SVD form of Horn's closed-form solution).
#include "core/geometry/horn.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace mct {

std::optional<AlignmentSummary> AlignPoints(const std::vector<Eigen::Vector3d>& a,
                                            const std::vector<Eigen::Vector3d>& b,
                                            bool with_scale) {
  const int n = static_cast<int>(a.size());
  if (n < 3 || b.size() != a.size()) return std::nullopt;
  Eigen::Matrix3Xd A(3, n), B(3, n);
  for (int i = 0; i < n; ++i) {
    A.col(i) = a[i];
    B.col(i) = b[i];
  }
  // Collinear or coincident points leave the rotation undetermined: every point within 1e-9
  // (relative) of the line through the centroid and the farthest point. Tested directly rather
  // than by an SVD of the 3 x n matrix, whose instantiation alone took 24 s of compile time.
  const Eigen::Matrix3Xd centred = A.colwise() - A.rowwise().mean();
  Eigen::Index far = 0;
  const double reach = centred.colwise().norm().maxCoeff(&far);
  const double tolerance = 1e-9 * std::max(1.0, reach);
  if (reach < tolerance) return std::nullopt;
  const Eigen::Vector3d axis = centred.col(far) / reach;
  double off_axis = 0.0;
  for (int i = 0; i < n; ++i) off_axis = std::max(off_axis, axis.cross(centred.col(i)).norm());
  if (off_axis < tolerance) return std::nullopt;
  const Eigen::Matrix4d T = Eigen::umeyama(A, B, with_scale);
  AlignmentSummary s;
  const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
  s.scale = with_scale ? std::cbrt(sR.determinant()) : 1.0;
  s.b_from_a = Rigid3d::FromMatrix(sR / s.scale, T.topRightCorner<3, 1>());
  double sum2 = 0.0, sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e =
        (s.scale * (s.b_from_a.rotation * a[i]) + s.b_from_a.translation - b[i]).norm();
    sum2 += e * e;
    sum += e;
  }
  s.rms = std::sqrt(sum2 / n);
  s.mean_error = sum / n;
  return s;
}

}  // namespace mct
