// Camera models. Pixel u = fx * xd + cx, v = fy * yd + cy, where (xd, yd) is the distorted
// normalised point of p_cam = (x, y, z), z forward. Models: pinhole-radtan (OpenCV k1,k2,p1,p2,k3)
// and fisheye-equidistant (OpenCV fisheye / Kannala-Brandt k1..k4, theta = atan2(r, z)).
#pragma once

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

namespace mct {

enum class CameraModel { kPinholeRadTan, kFisheyeEquidistant };

// "pinhole-radtan" / "fisheye-equidistant".
std::string_view CameraModelName(CameraModel model);
std::optional<CameraModel> CameraModelFromName(std::string_view name);
// Number of distortion coefficients the model uses (5 or 4).
int NumDistortionParams(CameraModel model);

// Intrinsic parameter vector layout shared by every solver: fx, fy, cx, cy, d0..d4 (unused = 0).
constexpr int kNumIntrinsics = 9;
using Intrinsics = std::array<double, kNumIntrinsics>;

struct Camera {
  std::string id;
  int width = 0;
  int height = 0;
  CameraModel model = CameraModel::kPinholeRadTan;
  Intrinsics params{};  // fx, fy, cx, cy, d0..d4

  double fx() const { return params[0]; }
  double fy() const { return params[1]; }
  double cx() const { return params[2]; }
  double cy() const { return params[3]; }
  bool Check(std::string* why = nullptr) const;
};

// Distortion of a normalised point (x, y) = (X/Z, Y/Z) for radtan; for fisheye, (x, y) is also
// X/Z, Y/Z but the caller must have z > 0 (use ProjectPoint for general directions).
// K: the coefficients' type, T or double (constants of a Jet T: the same values and derivatives
// as Jet constants would give, without the arithmetic on their zero derivatives).
template <typename T, typename K = T>
void DistortNormalized(CameraModel model, const K* d, const T& x, const T& y, T* xd, T* yd) {
  using std::atan;
  using std::sqrt;
  if (model == CameraModel::kPinholeRadTan) {
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
    *xd = x * radial + K(2) * d[2] * x * y + d[3] * (r2 + T(2) * x * x);
    *yd = y * radial + d[2] * (r2 + T(2) * y * y) + K(2) * d[3] * x * y;
  } else {
    const T r2 = x * x + y * y;
    if (r2 < T(1e-20)) {  // on the axis theta/r -> 1
      *xd = x;
      *yd = y;
      return;
    }
    const T r = sqrt(r2);
    const T theta = atan(r);
    const T t2 = theta * theta;
    const T theta_d = theta * (T(1) + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))));
    const T s = theta_d / r;
    *xd = x * s;
    *yd = y * s;
  }
}

// Projects a point in camera coordinates. Templated for Ceres autodiff.
// Returns false when the point is behind the camera (z <= 1e-9).
template <typename T, typename K = T>
bool ProjectPoint(CameraModel model, const K* intr, const T* p_cam, T* uv) {
  if (!(p_cam[2] > T(1e-9))) return false;
  const T x = p_cam[0] / p_cam[2];
  const T y = p_cam[1] / p_cam[2];
  T xd, yd;
  DistortNormalized(model, intr + 4, x, y, &xd, &yd);
  uv[0] = intr[0] * xd + intr[2];
  uv[1] = intr[1] * yd + intr[3];
  return true;
}

// Convenience overloads on Camera.
bool Project(const Camera& cam, const Eigen::Vector3d& p_cam, Eigen::Vector2d* uv);
// Analytic Jacobian of the pixel w.r.t. the camera-frame point (2x3), for trackers.
bool ProjectWithJacobian(const Camera& cam, const Eigen::Vector3d& p_cam, Eigen::Vector2d* uv,
                         Eigen::Matrix<double, 2, 3>* d_uv_d_p);
// Inverse of the distortion + intrinsics: pixel -> normalised (x, y) with z = 1 (Newton
// iterations). Returns false if it does not converge (outside the model's valid region).
bool Unproject(const Camera& cam, const Eigen::Vector2d& uv, Eigen::Vector2d* xy);
// Pixel -> unit viewing ray in camera coordinates. Unlike Unproject it also covers fisheye
// directions at or beyond 90 deg from the axis (z <= 0).
bool UnprojectRay(const Camera& cam, const Eigen::Vector2d& uv, Eigen::Vector3d* ray);

}  // namespace mct
