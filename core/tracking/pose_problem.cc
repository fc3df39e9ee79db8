// Residuals and analytic Jacobians of eq. 26. With q = R p + t (rig frame) and p_c = R_cr q + t_cr:
// dq/dw = -[R p]_x, dq/dv = I, so dr/ddelta = (duv/dp_c) R_cr [-[R p]_x | I].
#include "core/tracking/pose_problem.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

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
    case RobustLoss::kNone:
      break;
  }
  return {s, 1.0};
}

namespace {

// H += B^T Hc B, g += B^T gc with B = blockdiag(R, R): camera-axes blocks back to rig axes.
void AddCameraBlock(const Matrix6d& Hc, const Vector6d& gc, const Eigen::Matrix3d& R, Matrix6d* H,
                    Vector6d* g) {
  for (int i = 0; i < 2; ++i)
    for (int j = i; j < 2; ++j)
      H->block<3, 3>(3 * i, 3 * j).noalias() += R.transpose() * Hc.block<3, 3>(3 * i, 3 * j) * R;
  g->head<3>().noalias() += R.transpose() * gc.head<3>();
  g->tail<3>().noalias() += R.transpose() * gc.tail<3>();
}

// Intrinsics of one camera unpacked for the per-corner loop.
struct Lens {
  double fx, fy, cx, cy, k1, k2, p1, p2, k3;
  explicit Lens(const Camera& c)
      : fx(c.params[0]),
        fy(c.params[1]),
        cx(c.params[2]),
        cy(c.params[3]),
        k1(c.params[4]),
        k2(c.params[5]),
        p1(c.params[6]),
        p2(c.params[7]),
        k3(c.params[8]) {}
};

// Radtan projection and duv/dp_c, inlined: the same formulas as ProjectWithJacobian and
// DistortNormalized in core/geometry/camera.{h,cc} (checked by the tests against Project).
inline bool ProjectRadTan(const Lens& k, const Eigen::Vector3d& p, Eigen::Vector2d* uv,
                          Eigen::Matrix<double, 2, 3>* D) {
  if (!(p.z() > 1e-9)) return false;
  const double iz = 1.0 / p.z();
  const double x = p.x() * iz, y = p.y() * iz;
  const double x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
  const double radial = 1.0 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
  (*uv)(0) = k.fx * (x * radial + 2.0 * k.p1 * xy + k.p2 * (r2 + 2.0 * x2)) + k.cx;
  (*uv)(1) = k.fy * (y * radial + k.p1 * (r2 + 2.0 * y2) + 2.0 * k.p2 * xy) + k.cy;
  if (!D) return true;
  const double dradial = k.k1 + r2 * (2.0 * k.k2 + 3.0 * r2 * k.k3);
  const double j00 = radial + 2.0 * x2 * dradial + 2.0 * k.p1 * y + 6.0 * k.p2 * x;
  const double j01 = 2.0 * xy * dradial + 2.0 * k.p1 * x + 2.0 * k.p2 * y;
  const double j11 = radial + 2.0 * y2 * dradial + 6.0 * k.p1 * y + 2.0 * k.p2 * x;
  const double sx = k.fx * iz, sy = k.fy * iz;
  *D << sx * j00, sx * j01, -sx * (j00 * x + j01 * y), sy * j01, sy * j11,
      -sy * (j01 * x + j11 * y);
  return true;
}

// Camera-axes Jacobian of one corner's residual, K = [b x D_k | D_k] for the rows k of D.
inline void CornerK(const Eigen::Vector3d& b, const Eigen::Matrix<double, 2, 3>& D, double* K) {
  for (int k = 0; k < 2; ++k) {
    double* row = K + 6 * k;
    row[0] = b(1) * D(k, 2) - b(2) * D(k, 1);
    row[1] = b(2) * D(k, 0) - b(0) * D(k, 2);
    row[2] = b(0) * D(k, 1) - b(1) * D(k, 0);
    row[3] = D(k, 0);
    row[4] = D(k, 1);
    row[5] = D(k, 2);
  }
}

// Upper triangle of H += w K^T K (21 entries, row-major) and g += w K^T r. Hand-written:
// Eigen's triangular += of a lazy product is slow at this size.
inline void AccumulateNormal(const double* K, const Eigen::Vector2d& r, double w, double* h,
                             double* g) {
  int n = 0;
  for (int i = 0; i < 6; ++i) {
    const double a0 = w * K[i], a1 = w * K[6 + i];
    for (int j = i; j < 6; ++j) h[n++] += a0 * K[j] + a1 * K[6 + j];
    g[i] += a0 * r(0) + a1 * r(1);
  }
}

inline void AccumulateGradient(const double* K, const Eigen::Vector2d& r, double w, double* g) {
  const double r0 = w * r(0), r1 = w * r(1);
  for (int i = 0; i < 6; ++i) g[i] += K[i] * r0 + K[6 + i] * r1;
}

// What a pass computes: cost only; cost + normal equations (storing K if asked); cost + the
// gradient with the K stored by an earlier full pass (chord gradient).
enum class Pass { kCost, kFull, kChord };

// The corners of one camera (a run of `corners`); hc = 21 upper-triangle entries, gc in camera
// axes. Corner c maps to entry c - first of the corner_D buffers.
template <Pass kPass, bool kRadTan>
void EvaluateRun(const Camera& camera, const Eigen::Matrix3d& R_co, const Eigen::Vector3d& t_co,
                 const PoseCorner* first, const PoseCorner* begin, const PoseCorner* end,
                 const char* active, const TrackerOptions& options, double penalty,
                 PoseEvaluation* eval, double* hc, double* gc, const EvaluationBuffers& buf) {
  const Lens lens(camera);
  constexpr bool kJacobian = kPass == Pass::kFull;
  Eigen::Matrix<double, 2, 3> D;
  Eigen::Vector2d uv;
  double K[12];
  for (const PoseCorner* c = begin; c != end; ++c) {
    if (active && !active[c->detection]) continue;
    const Eigen::Vector3d b = R_co * c->p_object;
    const Eigen::Vector3d p_cam = b + t_co;
    bool in_front;
    if constexpr (kRadTan)
      in_front = ProjectRadTan(lens, p_cam, &uv, kJacobian ? &D : nullptr);
    else
      in_front =
          kJacobian ? ProjectWithJacobian(camera, p_cam, &uv, &D) : Project(camera, p_cam, &uv);
    if (!in_front) {
      eval->cost += penalty;
      ++eval->behind;
      if (buf.detection_sq)
        buf.detection_sq[c->detection] = std::numeric_limits<double>::infinity();
      continue;
    }
    const Eigen::Vector2d r = uv - c->uv;
    const double s = r.squaredNorm();
    const LossValue l = EvaluateLoss(options.loss, options.loss_px, s);
    eval->cost += l.rho;
    eval->squared_error += s;
    ++eval->corners;
    eval->min_depth = std::min(eval->min_depth, p_cam.z());
    if (buf.detection_sq) buf.detection_sq[c->detection] += s;
    if constexpr (kPass == Pass::kFull) {
      if (buf.corner_D) Eigen::Map<Eigen::Matrix<double, 2, 3>>(buf.corner_D + 6 * (c - first)) = D;
      eval->max_lever = std::max(eval->max_lever, b.squaredNorm());
      CornerK(b, D, K);
      AccumulateNormal(K, r, l.weight, hc, gc);
    } else if constexpr (kPass == Pass::kChord) {
      // The lever arm b is exact at this pose; only duv/dp_c comes from the linearisation.
      CornerK(b,
              Eigen::Map<const Eigen::Matrix<double, 2, 3>>(buf.corner_D_const + 6 * (c - first)),
              K);
      AccumulateGradient(K, r, l.weight, gc);
    }
  }
}

template <Pass kPass>
void EvaluateAll(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                 const char* active, const Rigid3d& rig_from_object, const TrackerOptions& options,
                 PoseEvaluation* eval, const EvaluationBuffers& buf) {
  const Eigen::Matrix3d R = rig_from_object.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = rig_from_object.translation;
  const double penalty =
      EvaluateLoss(options.loss, options.loss_px, kBehindCameraPenaltyPx * kBehindCameraPenaltyPx)
          .rho;
  eval->cost = 0.0;
  eval->squared_error = 0.0;
  eval->behind = 0;
  eval->corners = 0;
  eval->min_depth = std::numeric_limits<double>::infinity();
  eval->max_lever = 0.0;
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  const PoseCorner* const first = corners.data();
  const PoseCorner* const last = first + corners.size();
  for (const PoseCorner* run = first; run != last;) {
    const int cam = run->camera;
    const PoseCorner* run_end = run;
    while (run_end != last && run_end->camera == cam) ++run_end;
    const TrackerCamera& tc = cameras[cam];
    const Eigen::Matrix3d R_co = tc.camera_from_rig_R * R;
    const Eigen::Vector3d t_co = tc.camera_from_rig_R * t + tc.camera_from_rig_t;
    double hc[21] = {}, gc[6] = {};
    if (tc.camera.model == CameraModel::kPinholeRadTan)
      EvaluateRun<kPass, true>(tc.camera, R_co, t_co, first, run, run_end, active, options, penalty,
                               eval, hc, gc, buf);
    else
      EvaluateRun<kPass, false>(tc.camera, R_co, t_co, first, run, run_end, active, options,
                                penalty, eval, hc, gc, buf);
    if constexpr (kPass == Pass::kFull) {
      Matrix6d Hc;
      for (int i = 0, n = 0; i < 6; ++i)
        for (int j = i; j < 6; ++j, ++n) Hc(i, j) = Hc(j, i) = hc[n];
      AddCameraBlock(Hc, Eigen::Map<const Vector6d>(gc), tc.camera_from_rig_R, &H, &g);
    } else if constexpr (kPass == Pass::kChord) {
      const Eigen::Map<const Vector6d> gcv(gc);
      g.head<3>().noalias() += tc.camera_from_rig_R.transpose() * gcv.head<3>();
      g.tail<3>().noalias() += tc.camera_from_rig_R.transpose() * gcv.tail<3>();
    }
    run = run_end;
  }
  eval->max_lever = std::sqrt(eval->max_lever);
  if constexpr (kPass == Pass::kFull) eval->H = H.selfadjointView<Eigen::Upper>();
  if constexpr (kPass != Pass::kCost) eval->g = g;
}

}  // namespace

// Per camera in camera axes: b = R_co p, p_c = b + t_co, dp_c/ddelta = [-[b]_x | I] B with
// B = blockdiag(R_cr, R_cr), so K = duv/dp_c [-[b]_x | I] is accumulated and B applied once per
// camera (same J as CornerResidual, fewer operations per corner).
void EvaluatePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  const TrackerOptions& options, bool with_jacobian, PoseEvaluation* eval,
                  const EvaluationBuffers& buffers) {
  const char* a = active.empty() ? nullptr : active.data();
  if (with_jacobian)
    EvaluateAll<Pass::kFull>(cameras, corners, a, rig_from_object, options, eval, buffers);
  else
    EvaluateAll<Pass::kCost>(cameras, corners, a, rig_from_object, options, eval, buffers);
}

void EvaluatePoseChord(const std::vector<TrackerCamera>& cameras,
                       const std::vector<PoseCorner>& corners, const std::vector<char>& active,
                       const Rigid3d& rig_from_object, const TrackerOptions& options,
                       PoseEvaluation* eval, const EvaluationBuffers& buffers) {
  assert(buffers.corner_D_const);
  const char* a = active.empty() ? nullptr : active.data();
  EvaluateAll<Pass::kChord>(cameras, corners, a, rig_from_object, options, eval, buffers);
}

}  // namespace mct
