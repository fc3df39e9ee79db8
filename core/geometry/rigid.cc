// Rigid transform helpers.
#include "core/geometry/rigid.h"

#include <algorithm>
#include <cmath>

namespace mct {

double RotationAngleBetween(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Quaterniond d = a.rotation.conjugate() * b.rotation;
  const double w = std::min(1.0, std::abs(d.normalized().w()));
  return 2.0 * std::acos(w);
}

Eigen::Quaterniond CanonicalQuaternion(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond n = q.normalized();
  if (n.w() < 0.0) n.coeffs() = -n.coeffs();
  return n;
}

}  // namespace mct
