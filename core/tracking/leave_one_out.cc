// ObjectTracker::AppendLeaveOneOut: each camera's residuals under the pose of the other cameras
// (linearised leave-one-out, see tracker.h), the input of the bumped-camera detector.
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "core/tracking/tracker.h"

namespace mct {

void ObjectTracker::AppendLeaveOneOut(std::vector<std::vector<double>>* per_camera_rms) {
  // The last Track() returned a pose exactly when the state is tracking with no miss (Accept);
  // active_ and last_pose_ are then that pose's.
  if (state_ != TrackState::kTracking || misses_ != 0) return;
  const Eigen::Matrix3d R = last_pose_.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = last_pose_.translation;
  const size_t num_cameras = cameras_.size();
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  for (size_t c = 0; c < num_cameras; ++c) {
    loo_H_[c].setZero();
    loo_g_[c].setZero();
    loo_camera_[c] = 0;
  }
  // One Jacobian pass: every corner's r and J, and the IRLS normal equations per camera over the
  // corners the accepted pose used (the solver's own weights at its solution).
  for (size_t i = 0; i < corners_.size(); ++i) {
    const PoseCorner& k = corners_[i];
    loo_front_[i] = CornerResidual(cameras_[k.camera], R, t, k, &loo_r_[i], &loo_J_[i]);
    if (!loo_front_[i] || !active_[k.detection]) continue;
    const double w = EvaluateLoss(options_.loss, options_.loss_px, loo_r_[i].squaredNorm()).weight;
    // lazyProduct: coefficient-wise fixed-size code (Eigen's default would take its GEMM path).
    const Eigen::Matrix<double, 6, 2> wJt = w * loo_J_[i].transpose();
    loo_H_[k.camera] += wJt.lazyProduct(loo_J_[i]);
    loo_g_[k.camera] += wJt.lazyProduct(loo_r_[i]);
    loo_camera_[k.camera] = 1;
  }
  int used = 0;
  for (size_t c = 0; c < num_cameras; ++c) {
    H += loo_H_[c];
    g += loo_g_[c];
    used += loo_camera_[c];
  }
  // The step from the fused pose to the others' minimum (zero for a camera the pose did not
  // use) and the others' inverse normal matrix: the leave-one-out pose's covariance / sigma^2.
  for (size_t c = 0; c < num_cameras; ++c) {
    const int others = used - loo_camera_[c];
    if (others < 2) continue;
    const Eigen::LDLT<Matrix6d> ldlt(loo_camera_[c] ? Matrix6d(H - loo_H_[c]) : H);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) continue;
    loo_dx_[c].setZero();
    if (loo_camera_[c]) loo_dx_[c] = -ldlt.solve(g - loo_g_[c]);
    loo_Hinv_[c] = loo_camera_[c] ? Matrix6d(H - loo_H_[c]).inverse() : H.inverse();
    if (!loo_dx_[c].allFinite() || !loo_Hinv_[c].allFinite()) continue;
    loo_camera_[c] = 2;
  }
  // Per detection (its 4 corners are consecutive): r + J dx of its camera, deflated by the
  // residual variance the others' pose uncertainty adds (E|r|^2 = sigma^2 (2 + tr J Hinv J^T)
  // under no move), so that a camera predicted from two others' poorly constrained pose and one
  // predicted from many give the same statistic for the same corner noise.
  for (size_t i = 0; i + 3 < corners_.size(); i += 4) {
    const int c = corners_[i].camera;
    if (loo_camera_[c] != 2) continue;
    double sq = 0.0;
    bool front = true;
    Eigen::Matrix<double, 2, 6> J_mean = Eigen::Matrix<double, 2, 6>::Zero();
    for (size_t l = i; l < i + 4; ++l) {
      front = front && loo_front_[l];
      sq += (loo_r_[l] + loo_J_[l].lazyProduct(loo_dx_[c])).squaredNorm();
      J_mean += 0.25 * loo_J_[l];
    }
    // The 4 corners are a marker apart (centimetres at a metre): one leverage for all four.
    const Eigen::Matrix<double, 2, 6> JH = J_mean.lazyProduct(loo_Hinv_[c]);
    const double expected = 4.0 * (2.0 + JH.cwiseProduct(J_mean).sum());
    if (front) (*per_camera_rms)[c].push_back(std::sqrt(2.0 * sq / expected));
  }
  // Excluded cameras: not in the pose, so their residuals at the pose itself (dx = 0).
  Eigen::Vector2d r;
  Eigen::Matrix<double, 2, 6> J;
  for (size_t i = 0; i + 3 < excluded_corners_.size(); i += 4) {
    const int c = excluded_corners_[i].camera;
    if (loo_camera_[c] != 2) continue;
    double sq = 0.0;
    bool front = true;
    for (size_t l = i; l < i + 4 && front; ++l) {
      front = CornerResidual(cameras_[c], R, t, excluded_corners_[l], &r, l == i ? &J : nullptr);
      sq += r.squaredNorm();
    }
    const double expected = 4.0 * (2.0 + (J * loo_Hinv_[c] * J.transpose()).trace());
    if (front) (*per_camera_rms)[c].push_back(std::sqrt(2.0 * sq / expected));
  }
}

}  // namespace mct
