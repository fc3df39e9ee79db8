// The 6-DoF problem of paper eq. 26: corners of known object points seen by fixed cameras.
// Perturbation delta = [w (rad), v (m)] of rig_from_object = (R, t), both in rig axes, rotation
// about the object origin: R' = Exp(w) R, t' = t + v (so v is the covariance of the position).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "core/geometry/camera.h"
#include "core/geometry/rigid.h"
#include "core/tracking/tracker_options.h"

namespace mct {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// rig_from_object after the perturbation delta (see the header comment).
Rigid3d ApplyPerturbation(const Rigid3d& rig_from_object, const Vector6d& delta);
// Inverse of ApplyPerturbation: delta with ApplyPerturbation(from, delta) == to.
Vector6d PerturbationBetween(const Rigid3d& from, const Rigid3d& to);

struct TrackerCamera {
  Camera camera;
  Eigen::Matrix3d camera_from_rig_R;
  Eigen::Vector3d camera_from_rig_t;
};

// One detected corner: its point in the object frame and its raw pixel.
struct PoseCorner {
  Eigen::Vector3d p_object;
  Eigen::Vector2d uv;
  int camera = 0;
  int detection = 0;  // index into the caller's detection list
};

// Residual r = Project(camera_from_rig * rig_from_object * p_object) - uv and, if J is not null,
// dr/ddelta (2x6). R_ro must equal rig_from_object's rotation matrix. False if behind camera.
bool CornerResidual(const TrackerCamera& cam, const Eigen::Matrix3d& R_ro,
                    const Eigen::Vector3d& t_ro, const PoseCorner& corner, Eigen::Vector2d* r,
                    Eigen::Matrix<double, 2, 6>* J);

// rho(s) and rho'(s) of the robust loss for s = |r|^2 (see tracker_options.h).
struct LossValue {
  double rho;
  double weight;  // rho'(s), the IRLS weight
};
LossValue EvaluateLoss(RobustLoss loss, double scale_px, double s);

// Robust cost sum rho(|r_i|^2) over the active corners; with H/g not null also the IRLS normal
// equations H = sum w J^T J, g = sum w J^T r. A corner behind its camera adds rho(penalty^2)
// with no gradient, so candidate poses that are wrong stay comparable instead of infinite.
struct PoseEvaluation {
  double cost = 0.0;
  double squared_error = 0.0;  // sum |r|^2 over corners in front of the cameras
  int behind = 0;              // corners behind their camera
  int corners = 0;             // corners in front of their camera
  double min_depth = 0.0;      // smallest camera-frame depth of those corners (m)
  double max_lever = 0.0;      // full pass: largest |R p_object| of those corners (m)
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
};
constexpr double kBehindCameraPenaltyPx = 1000.0;

// Optional outputs/inputs of an evaluation pass.
struct EvaluationBuffers {
  // detection_sq[d] += |r|^2 for each active corner of detection d (+inf if one is behind its
  // camera); the caller zeroes it (one entry per detection).
  double* detection_sq = nullptr;
  // Full pass: per corner i, D_i = duv/dp_c (2x3 column-major, 6 doubles at 6 i) is written
  // here (6 x corners.size() doubles).
  double* corner_D = nullptr;
  // Chord pass: the D_i written by an earlier full pass (with the same corners and cameras).
  const double* corner_D_const = nullptr;
};

// active[d] == 0 excludes detection d (empty = all active).
void EvaluatePose(const std::vector<TrackerCamera>& cameras, const std::vector<PoseCorner>& corners,
                  const std::vector<char>& active, const Rigid3d& rig_from_object,
                  const TrackerOptions& options, bool with_jacobian, PoseEvaluation* eval,
                  const EvaluationBuffers& buffers = {});

// Cost at rig_from_object and the chord gradient g = sum w J^T r where J uses the projection
// Jacobians D_i stored by a full pass at a nearby pose (buffers.corner_D_const) and the exact
// lever arms at rig_from_object; eval->H is left unchanged. About 40% of a full pass; equals the
// exact gradient at the linearisation point, and differs from it by the relative change of D,
// ~ (|w| max_lever + |v|) / min_depth for a pose change [w, v].
void EvaluatePoseChord(const std::vector<TrackerCamera>& cameras,
                       const std::vector<PoseCorner>& corners, const std::vector<char>& active,
                       const Rigid3d& rig_from_object, const TrackerOptions& options,
                       PoseEvaluation* eval, const EvaluationBuffers& buffers);

}  // namespace mct
