// Camera models: names, checks, analytic Jacobians and the iterative inverse of the distortion.
#include "core/geometry/camera.h"

#include <Eigen/Dense>

namespace mct {
namespace {

// Jacobian of DistortNormalized w.r.t. (x, y).
Eigen::Matrix2d DistortionJacobian(CameraModel model, const double* d, double x, double y) {
  Eigen::Matrix2d J;
  if (model == CameraModel::kPinholeRadTan) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
    const double dradial = d[0] + r2 * (2.0 * d[1] + 3.0 * r2 * d[4]);  // d radial / d r2
    const double p1 = d[2], p2 = d[3];
    J(0, 0) = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    J(0, 1) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    J(1, 0) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    J(1, 1) = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
    return J;
  }
  const double r2 = x * x + y * y;
  if (r2 < 1e-20) return Eigen::Matrix2d::Identity();
  const double r = std::sqrt(r2);
  const double theta = std::atan(r);
  const double t2 = theta * theta;
  const double theta_d = theta * (1.0 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))));
  const double dtheta_d =
      1.0 + t2 * (3.0 * d[0] + t2 * (5.0 * d[1] + t2 * (7.0 * d[2] + t2 * 9.0 * d[3])));
  const double s = theta_d / r;
  const double ds_dr = (dtheta_d / (1.0 + r2) * r - theta_d) / r2;
  const Eigen::Vector2d v(x, y);
  J = s * Eigen::Matrix2d::Identity() + (ds_dr / r) * v * v.transpose();
  return J;
}

}  // namespace

std::string_view CameraModelName(CameraModel model) {
  return model == CameraModel::kPinholeRadTan ? "pinhole-radtan" : "fisheye-equidistant";
}

std::optional<CameraModel> CameraModelFromName(std::string_view name) {
  if (name == "pinhole-radtan") return CameraModel::kPinholeRadTan;
  if (name == "fisheye-equidistant") return CameraModel::kFisheyeEquidistant;
  return std::nullopt;
}

int NumDistortionParams(CameraModel model) { return model == CameraModel::kPinholeRadTan ? 5 : 4; }

bool Camera::Check(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = "camera '" + id + "': " + msg;
    return false;
  };
  if (id.empty()) return fail("empty id");
  if (width <= 0 || height <= 0) return fail("image size must be positive");
  for (double p : params)
    if (!std::isfinite(p)) return fail("non-finite intrinsic parameter");
  if (!(fx() > 0.0) || !(fy() > 0.0)) return fail("focal lengths must be positive");
  for (int i = 4 + NumDistortionParams(model); i < kNumIntrinsics; ++i)
    if (params[i] != 0.0) return fail("unused distortion coefficient is not zero");
  return true;
}

bool Project(const Camera& cam, const Eigen::Vector3d& p_cam, Eigen::Vector2d* uv) {
  return ProjectPoint(cam.model, cam.params.data(), p_cam.data(), uv->data());
}

bool ProjectWithJacobian(const Camera& cam, const Eigen::Vector3d& p_cam, Eigen::Vector2d* uv,
                         Eigen::Matrix<double, 2, 3>* d_uv_d_p) {
  if (!(p_cam.z() > 1e-9)) return false;
  const double iz = 1.0 / p_cam.z();
  const double x = p_cam.x() * iz, y = p_cam.y() * iz;
  const double* d = cam.params.data() + 4;
  double xd, yd;
  DistortNormalized(cam.model, d, x, y, &xd, &yd);
  (*uv) << cam.fx() * xd + cam.cx(), cam.fy() * yd + cam.cy();
  if (d_uv_d_p) {
    Eigen::Matrix<double, 2, 3> dn_dp;
    dn_dp << iz, 0.0, -x * iz, 0.0, iz, -y * iz;
    const Eigen::Matrix2d Jd = DistortionJacobian(cam.model, d, x, y);
    const Eigen::Matrix2d F = Eigen::Vector2d(cam.fx(), cam.fy()).asDiagonal();
    *d_uv_d_p = F * Jd * dn_dp;
  }
  return true;
}

bool Unproject(const Camera& cam, const Eigen::Vector2d& uv, Eigen::Vector2d* xy) {
  const Eigen::Vector2d target((uv.x() - cam.cx()) / cam.fx(), (uv.y() - cam.cy()) / cam.fy());
  const double* d = cam.params.data() + 4;
  if (cam.model == CameraModel::kFisheyeEquidistant) {
    Eigen::Vector3d ray;
    if (!UnprojectRay(cam, uv, &ray) || !(ray.z() > 1e-6)) return false;
    *xy = ray.head<2>() / ray.z();
    return true;
  }
  Eigen::Vector2d p = target;
  for (int it = 0; it < 30; ++it) {
    double xd, yd;
    DistortNormalized(cam.model, d, p.x(), p.y(), &xd, &yd);
    const Eigen::Vector2d r(xd - target.x(), yd - target.y());
    if (r.squaredNorm() < 1e-26) break;
    const Eigen::Matrix2d J = DistortionJacobian(cam.model, d, p.x(), p.y());
    if (!(std::abs(J.determinant()) > 1e-12)) return false;
    p -= J.inverse() * r;
    if (!p.allFinite()) return false;
  }
  double xd, yd;
  DistortNormalized(cam.model, d, p.x(), p.y(), &xd, &yd);
  if (std::hypot(xd - target.x(), yd - target.y()) > 1e-9) return false;
  *xy = p;
  return true;
}

bool UnprojectRay(const Camera& cam, const Eigen::Vector2d& uv, Eigen::Vector3d* ray) {
  if (cam.model == CameraModel::kPinholeRadTan) {
    Eigen::Vector2d xy;
    if (!Unproject(cam, uv, &xy)) return false;
    *ray = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
    return true;
  }
  // Fisheye: solve theta_d(theta) = |target| in 1D; the ray is at angle theta from the axis.
  const Eigen::Vector2d target((uv.x() - cam.cx()) / cam.fx(), (uv.y() - cam.cy()) / cam.fy());
  const double* d = cam.params.data() + 4;
  const double rd = target.norm();
  if (rd < 1e-15) {
    *ray = Eigen::Vector3d::UnitZ();
    return true;
  }
  double theta = rd;
  for (int it = 0; it < 50; ++it) {
    const double t2 = theta * theta;
    const double f = theta * (1.0 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3])))) - rd;
    const double df =
        1.0 + t2 * (3.0 * d[0] + t2 * (5.0 * d[1] + t2 * (7.0 * d[2] + t2 * 9.0 * d[3])));
    if (!(df > 1e-9)) return false;  // theta_d must be increasing: outside the valid model
    const double step = f / df;
    theta -= step;
    if (std::abs(step) < 1e-15) break;
  }
  if (!(theta > 0.0 && theta < 3.1)) return false;
  const Eigen::Vector2d dir = target / rd;
  *ray = Eigen::Vector3d(std::sin(theta) * dir.x(), std::sin(theta) * dir.y(), std::cos(theta));
  return true;
}

}  // namespace mct
