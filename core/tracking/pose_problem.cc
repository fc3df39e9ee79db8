// Residuals and analytic Jacobians of eq. 26. With q = R p + t (rig frame) and p_c = R_cr q + t_cr:
// dq/dw = -[R p]_x, dq/dv = I, so dr/ddelta = (duv/dp_c) R_cr [-[R p]_x | I].
#include "core/tracking/pose_problem.h"

#include <cmath>

namespace mct {

Rigid3d ApplyPerturbation(const Rigid3d& rig_from_object, const Vector6d& delta) {
  const Rigid3d rot = Rigid3d::FromAngleAxis(delta.head<3>(), Eigen::Vector3d::Zero());
  return Rigid3d((rot.rotation * rig_from_object.rotation).normalized(),
                 rig_from_object.translation + delta.tail<3>());
}

Vector6d PerturbationBetween(const Rigid3d& from, const Rigid3d& to) {
  const Eigen::AngleAxisd aa(to.rotation * from.rotation.conjugate());
  Vector6d delta;
  delta.head<3>() = aa.angle() * aa.axis();
  delta.tail<3>() = to.translation - from.translation;
  return delta;
}

bool CornerResidual(const TrackerCamera& cam, const Eigen::Matrix3d& R_ro,
                    const Eigen::Vector3d& t_ro, const PoseCorner& corner, Eigen::Vector2d* r,
                    Eigen::Matrix<double, 2, 6>* J) {
  const Eigen::Vector3d a = R_ro * corner.p_object;  // object point, rig axes, about object origin
  const Eigen::Vector3d p_cam = cam.camera_from_rig_R * (a + t_ro) + cam.camera_from_rig_t;
  Eigen::Vector2d uv;
  if (!J) {
    if (!Project(cam.camera, p_cam, &uv)) return false;
    *r = uv - corner.uv;
    return true;
  }
  Eigen::Matrix<double, 2, 3> d_uv_d_p;
  if (!ProjectWithJacobian(cam.camera, p_cam, &uv, &d_uv_d_p)) return false;
  *r = uv - corner.uv;
  const Eigen::Matrix<double, 2, 3> A = d_uv_d_p * cam.camera_from_rig_R;
  // Row k of A (-[a]_x) is (a x A_k)^T.
  J->template block<1, 3>(0, 0) = a.cross(A.row(0).transpose()).transpose();
  J->template block<1, 3>(1, 0) = a.cross(A.row(1).transpose()).transpose();
  J->rightCols<3>() = A;
  return true;
}

LossValue EvaluateLoss(RobustLoss loss, double scale_px, double s) {
  const double k2 = scale_px * scale_px;
  switch (loss) {
    case RobustLoss::kHuber:
      if (s <= k2) return {s, 1.0};
      {
        const double n = std::sqrt(s);
        return {2.0 * scale_px * n - k2, scale_px / n};
      }
    case RobustLoss::kCauchy:
      return {k2 * std::log1p(s / k2), 1.0 / (1.0 + s / k2)};
    case RobustLoss::kTrivial:
      break;
  }
  return {s, 1.0};
}

namespace {

// H += B^T Hc B, g += B^T gc with B = blockdiag(R, R): camera-axes blocks back to rig axes.
void AddCameraBlock(const Matrix6d& Hc_upper, const Vector6d& gc, const Eigen::Matrix3d& R,
                    Matrix6d* H, Vector6d* g) {
  const Matrix6d Hc = Hc_upper.selfadjointView<Eigen::Upper>();
  for (int i = 0; i < 2; ++i)
    for (int j = i; j < 2; ++j)
      H->block<3, 3>(3 * i, 3 * j).noalias() += R.transpose() * Hc.block<3, 3>(3 * i, 3 * j) * R;
  g->head<3>().noalias() += R.transpose() * gc.head<3>();
  g->tail<3>().noalias() += R.transpose() * gc.tail<3>();
}

}  // namespace

// Per camera in camera axes: b = R_co p, p_c = b + t_co, dp_c/ddelta = [-[b]_x | I] B with
// B = blockdiag(R_cr, R_cr), so K = duv/dp_c [-[b]_x | I] is accumulated and B applied once per
// camera (same J as CornerResidual, fewer operations per corner).
void EvaluatePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  const TrackerOptions& options, bool with_jacobian, PoseEvaluation* eval) {
  const Eigen::Matrix3d R = rig_from_object.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = rig_from_object.translation;
  const double penalty = EvaluateLoss(options.loss, options.loss_scale_px,
                                      kBehindCameraPenaltyPx * kBehindCameraPenaltyPx)
                             .rho;
  eval->cost = 0.0;
  eval->squared_error = 0.0;
  eval->behind = 0;
  eval->corners = 0;
  Matrix6d H = Matrix6d::Zero(), Hc = Matrix6d::Zero();  // Hc: upper triangle only
  Vector6d g = Vector6d::Zero(), gc = Vector6d::Zero();
  int cam = -1;
  Eigen::Matrix3d R_co = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_co = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 2, 3> D;
  Eigen::Matrix<double, 2, 6> K;
  Eigen::Vector2d uv;
  for (const PoseCorner& c : corners) {
    if (!active.empty() && !active[c.detection]) continue;
    if (c.camera != cam) {
      if (with_jacobian && cam >= 0) AddCameraBlock(Hc, gc, cameras[cam].camera_from_rig_R, &H, &g);
      Hc.setZero();
      gc.setZero();
      cam = c.camera;
      R_co = cameras[cam].camera_from_rig_R * R;
      t_co = cameras[cam].camera_from_rig_R * t + cameras[cam].camera_from_rig_t;
    }
    const Eigen::Vector3d b = R_co * c.p_object;
    const Eigen::Vector3d p_cam = b + t_co;
    const bool in_front = with_jacobian ? ProjectWithJacobian(cameras[cam].camera, p_cam, &uv, &D)
                                        : Project(cameras[cam].camera, p_cam, &uv);
    if (!in_front) {
      eval->cost += penalty;
      ++eval->behind;
      continue;
    }
    const Eigen::Vector2d r = uv - c.uv;
    const double s = r.squaredNorm();
    const LossValue l = EvaluateLoss(options.loss, options.loss_scale_px, s);
    eval->cost += l.rho;
    eval->squared_error += s;
    ++eval->corners;
    if (!with_jacobian) continue;
    K.block<1, 3>(0, 0) = b.cross(D.row(0).transpose()).transpose();
    K.block<1, 3>(1, 0) = b.cross(D.row(1).transpose()).transpose();
    K.rightCols<3>() = D;
    // Upper triangle of w K^T K by hand: Eigen's triangular += of a lazy product is slow here.
    for (int i = 0; i < 6; ++i) {
      const double a0 = l.weight * K(0, i), a1 = l.weight * K(1, i);
      for (int j = i; j < 6; ++j) Hc(i, j) += a0 * K(0, j) + a1 * K(1, j);
      gc(i) += a0 * r(0) + a1 * r(1);
    }
  }
  if (!with_jacobian) return;
  if (cam >= 0) AddCameraBlock(Hc, gc, cameras[cam].camera_from_rig_R, &H, &g);
  eval->H = H.selfadjointView<Eigen::Upper>();
  eval->g = g;
}

}  // namespace mct
