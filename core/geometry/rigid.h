// Rigid transforms. `a_from_b` maps points of frame b into frame a: p_a = a_from_b * p_b.
// Rotation as a unit quaternion (Eigen stores x,y,z,w; files use [w,x,y,z]); translation in metres.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mct {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : rotation(q), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Rigid3d operator*(const Rigid3d& b) const {
    return Rigid3d(rotation * b.rotation, rotation * b.translation + translation);
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return Rigid3d(qi, -(qi * translation));
  }
  Eigen::Matrix4d Matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
    m.topRightCorner<3, 1>() = translation;
    return m;
  }
  static Rigid3d FromMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    return Rigid3d(Eigen::Quaterniond(R).normalized(), t);
  }
  // Rotation vector (axis * angle, radians) + translation, the 6 parameters used by solvers.
  static Rigid3d FromAngleAxis(const Eigen::Vector3d& aa, const Eigen::Vector3d& t) {
    const double angle = aa.norm();
    if (angle < 1e-15) return Rigid3d(Eigen::Quaterniond::Identity(), t);
    return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, aa / angle)), t);
  }
};

// Angle of the relative rotation between two transforms, radians in [0, pi].
double RotationAngleBetween(const Rigid3d& a, const Rigid3d& b);

// Quaternion with w >= 0 (a canonical sign, so that files and bit-for-bit checks are stable).
Eigen::Quaterniond CanonicalQuaternion(const Eigen::Quaterniond& q);

}  // namespace mct
