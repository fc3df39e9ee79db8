// The Ceres problem. Huber: ceres::HuberLoss(2 * huber_px) on the 8-residual block, whose squared
// norm is 4 * rms^2, so the loss turns linear when the detection's corner RMS exceeds huber_px
// (a detection, not a corner, is the unit of failure: wrong id, wrong marker).
// Linear solver: SPARSE_SCHUR with frames eliminated first. Measured on 1200 frame-sets x 5
// cameras x 8 markers (2 cores): see the comment at kLinearSolver.
#include "core/mapping/bundle.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <memory>

#include <ceres/ceres.h>
#include <ceres/product_manifold.h>

#include "core/geometry/calibration.h"

namespace mct::mapping {
namespace {

// Measured on 1200 frame-sets x 5 cameras x 8 markers (19k detections, 2 cores, 1 thread):
// SPARSE_SCHUR (SuiteSparse) 0.36 s, DENSE_SCHUR 0.35 s, ITERATIVE_SCHUR 1.97 s of linear solver
// over 6 iterations. The reduced camera+marker system is tiny (<100 dims), so sparse and dense
// tie; SPARSE_SCHUR is kept because it keeps scaling when cameras/markers grow.
constexpr ceres::LinearSolverType kLinearSolver = ceres::SPARSE_SCHUR;

// camera_from_marker = (qc, tc) * (qf, tf) * (qm, tm), then corners projected. Quaternions are
// Eigen-ordered (x, y, z, w) as EigenQuaternionManifold expects.
// Each pose block is 7 doubles: quaternion x, y, z, w then translation (one block per pose so
// that the frames form an independent set for the Schur elimination).
template <typename T>
bool Residuals(CameraModel model, double side, const double* obs, const T* intr, const T* cam,
               const T* frame, const T* marker, T* res) {
  using Q = Eigen::Quaternion<T>;
  using V = Eigen::Matrix<T, 3, 1>;
  const Eigen::Map<const Q> Qc(cam), Qf(frame), Qm(marker);
  const Eigen::Map<const V> Tc(cam + 4), Tf(frame + 4), Tm(marker + 4);
  const Q q = Qc * Qf * Qm;
  const V t = Qc * (Qf * Tm + Tf) + Tc;
  const Eigen::Matrix<T, 3, 3> R = q.toRotationMatrix();
  const double h = side / 2.0;
  const double cx[4] = {-h, h, h, -h}, cy[4] = {h, h, -h, -h};  // MarkerCorners order
  for (int l = 0; l < 4; ++l) {
    const V p = R.col(0) * T(cx[l]) + R.col(1) * T(cy[l]) + t;
    T uv[2];
    if (!ProjectPoint(model, intr, p.data(), uv)) return false;
    res[2 * l] = uv[0] - T(obs[2 * l]);
    res[2 * l + 1] = uv[1] - T(obs[2 * l + 1]);
  }
  return true;
}

struct FixedIntrinsicsCost {
  CameraModel model;
  double side;
  double obs[8];
  Intrinsics intr;
  template <typename T>
  bool operator()(const T* cam, const T* frame, const T* marker, T* res) const {
    T k[kNumIntrinsics];
    for (int i = 0; i < kNumIntrinsics; ++i) k[i] = T(intr[i]);
    return Residuals(model, side, obs, k, cam, frame, marker, res);
  }
};

struct FreeIntrinsicsCost {
  CameraModel model;
  double side;
  double obs[8];
  template <typename T>
  bool operator()(const T* cam, const T* frame, const T* marker, const T* intr, T* res) const {
    return Residuals(model, side, obs, intr, cam, frame, marker, res);
  }
};

// Same model with analytic pose Jacobians (the autodiff version spent ~15 us per detection in
// 21-dimensional jets; this ~1 us). Each pose is perturbed on the left as Ceres'
// EigenQuaternionManifold does (q <- [cos|d|, sin|d| d/|d|] * q, i.e. a rotation by 2d), so the
// local Jacobian is 2 * dp/domega and the ambient one is local * PlusJacobian(q)^T (the columns
// of PlusJacobian are orthonormal and orthogonal to q). The pixel Jacobian comes from
// ProjectPoint<Jet<double, 3>>: autodiff through the same projection, distortion included.
//
// free_size (a steep view, MapperOptions::max_view_angle_deg): the marker's apparent size s is
// not trusted, so it is eliminated in closed form (variable projection): the residual is
// r(s*) with s* = argmin_s |r(s)|^2 (Gauss-Newton in s, 2 steps from 1: r is nearly linear in s),
// and the Jacobian is Kaufman's (I - u u^T) J with u = dr/ds / |dr/ds|. It constrains the frame's
// rotation and the marker's position across the line of sight but not the distance along it, with
// no parameter block of its own (a free size block in the reduced camera system cost 3x the solve
// time).
class AnalyticDetectionCost : public ceres::SizedCostFunction<8, 7, 7, 7> {
 public:
  AnalyticDetectionCost(CameraModel model, double side, const double* obs, const Intrinsics& intr,
                        bool free_size = false)
      : model_(model), side_(side), intr_(intr), free_size_(free_size) {
    std::copy(obs, obs + 8, obs_);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!free_size_) return EvaluateScaled(1.0, parameters, residuals, jacobians, nullptr);
    double s = 1.0, dr_ds[8];
    for (int step = 0; step < 2; ++step) {
      if (!EvaluateScaled(s, parameters, residuals, nullptr, dr_ds)) return false;
      double num = 0.0, den = 0.0;
      for (int i = 0; i < 8; ++i) num += dr_ds[i] * residuals[i], den += dr_ds[i] * dr_ds[i];
      // den is 0 only for a degenerate (edge-on) marker; keep the size then. The clamp keeps a
      // wild step (a corner near the image plane) from folding the marker.
      if (!(den > 0.0)) break;
      s = std::clamp(s - num / den, 0.5, 2.0);
    }
    if (!EvaluateScaled(s, parameters, residuals, jacobians, dr_ds)) return false;
    if (!jacobians) return true;
    const Eigen::Map<const Eigen::Matrix<double, 8, 1>> g(dr_ds);
    const double g2 = g.squaredNorm();
    if (!(g2 > 0.0)) return true;
    for (int b = 0; b < 3; ++b) {
      if (!jacobians[b]) continue;
      Eigen::Map<Eigen::Matrix<double, 8, 7, Eigen::RowMajor>> J(jacobians[b]);
      J -= g * ((g.transpose() * J) / g2);
    }
    return true;
  }

 private:
  // The residuals (and Jacobians) with the marker's side scaled by `scale`; dr_ds (8, may be
  // null): d residual / d scale.
  bool EvaluateScaled(double scale, double const* const* parameters, double* residuals,
                      double** jacobians, double* dr_ds) const {
    using Mat3 = Eigen::Matrix3d;
    using Vec3 = Eigen::Vector3d;
    const double* pose[3] = {parameters[0], parameters[1], parameters[2]};  // C, F, M
    Mat3 R[3];
    Vec3 t[3];
    for (int b = 0; b < 3; ++b) {
      R[b] = Eigen::Map<const Eigen::Quaterniond>(pose[b]).toRotationMatrix();
      t[b] = Vec3(pose[b][4], pose[b][5], pose[b][6]);
    }
    const Mat3 R_cf = R[0] * R[1];
    Eigen::Matrix<double, 4, 3, Eigen::RowMajor> plus[3];
    const ceres::EigenQuaternionManifold quaternion;
    for (int b = 0; b < 3; ++b)
      if (jacobians && jacobians[b]) quaternion.PlusJacobian(pose[b], plus[b].data());
    const double h = scale * side_ / 2.0;
    const double cx[4] = {-h, h, h, -h}, cy[4] = {h, h, -h, -h};
    using Jet3 = ceres::Jet<double, 3>;
    for (int l = 0; l < 4; ++l) {
      const Vec3 x_m = R[2].col(0) * cx[l] + R[2].col(1) * cy[l];  // R_M X
      const Vec3 p_o = x_m + t[2];
      const Vec3 f_o = R[1] * p_o;  // R_F p_o
      const Vec3 p_r = f_o + t[1];
      const Vec3 c_r = R[0] * p_r;  // R_C p_r
      const Jet3 p_c[3] = {Jet3(c_r.x() + t[0].x(), 0), Jet3(c_r.y() + t[0].y(), 1),
                           Jet3(c_r.z() + t[0].z(), 2)};
      Jet3 uv[2];
      if (!ProjectPoint(model_, intr_.data(), p_c, uv)) return false;  // K = double
      residuals[2 * l] = uv[0].a - obs_[2 * l];
      residuals[2 * l + 1] = uv[1].a - obs_[2 * l + 1];
      if (!jacobians && !dr_ds) continue;
      Eigen::Matrix<double, 2, 3> J_p;
      J_p.row(0) = uv[0].v.transpose();
      J_p.row(1) = uv[1].v.transpose();
      if (dr_ds) {  // p_c = s R_cf (R_M X) + const
        const Eigen::Vector2d d = J_p * (R_cf * x_m) / scale;
        dr_ds[2 * l] = d.x(), dr_ds[2 * l + 1] = d.y();
      }
      if (!jacobians) continue;
      // dp_c / d(omega, t) of C, F, M.
      const Mat3 d_rot[3] = {-Skew(c_r), -R[0] * Skew(f_o), -R_cf * Skew(x_m)};
      const Mat3 d_tr[3] = {Mat3::Identity(), R[0], R_cf};
      for (int b = 0; b < 3; ++b) {
        if (!jacobians[b]) continue;
        Eigen::Map<Eigen::Matrix<double, 8, 7, Eigen::RowMajor>> J(jacobians[b]);
        const Eigen::Matrix<double, 2, 3> local = 2.0 * J_p * d_rot[b];
        J.block<2, 4>(2 * l, 0) = local * plus[b].transpose();
        J.block<2, 3>(2 * l, 4) = J_p * d_tr[b];
      }
    }
    return true;
  }

  static Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
    Eigen::Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
  }
  CameraModel model_;
  double side_;
  double obs_[8];
  Intrinsics intr_;
  bool free_size_;
};

// Pose block layout: qx, qy, qz, qw, tx, ty, tz.
void SetPose(const Rigid3d& r, double* p) {
  const Eigen::Quaterniond n = r.rotation.normalized();
  p[0] = n.x(), p[1] = n.y(), p[2] = n.z(), p[3] = n.w();
  for (int i = 0; i < 3; ++i) p[4 + i] = r.translation[i];
}
Rigid3d GetPose(const double* p) {
  return Rigid3d(Eigen::Quaterniond(p[3], p[0], p[1], p[2]).normalized(),
                 Eigen::Vector3d(p[4], p[5], p[6]));
}
using PoseManifold =
    ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>;

// All parameters in ONE buffer, in a fixed logical order: Ceres orders the blocks of an
// elimination group by address (std::set<double*>), so separate allocations would make the
// floating-point summation order, hence the result's last bits, vary from run to run.
struct Parameters {
  std::vector<double> buffer;
  int num_cameras = 0;
  std::map<int, int> marker_index;
  double* intrinsics(int c) { return buffer.data() + kNumIntrinsics * c; }
  double* camera(int c) { return buffer.data() + kNumIntrinsics * num_cameras + 7 * c; }
  double* marker(int id) { return camera(num_cameras + marker_index.at(id)); }
  double* frame(int f) { return camera(num_cameras + static_cast<int>(marker_index.size()) + f); }
};

// One Ceres solve over the active detections; returns iterations used.
// free_size: detections (by index; empty: none) fitted with their size eliminated
// (AnalyticDetectionCost's free_size; never with refine_intrinsics, see SteepViews).
int Solve(const HypothesisSet& hyps, const BundleGauge& gauge, const MapperOptions& options,
          const std::vector<bool>& free_size, MapState* state, std::string* report) {
  Parameters par;
  par.num_cameras = static_cast<int>(state->cameras.size());
  for (const auto& [id, pose] : state->object_from_marker)
    par.marker_index[id] = static_cast<int>(par.marker_index.size());
  const int num_frames = static_cast<int>(state->rig_from_object.size());
  const size_t poses_end = kNumIntrinsics * par.num_cameras +
                           7 * (par.num_cameras + par.marker_index.size() + num_frames);
  par.buffer.assign(poses_end, 0.0);
  for (int c = 0; c < par.num_cameras; ++c) {
    SetPose(state->camera_from_rig[c], par.camera(c));
    std::copy(state->cameras[c].params.begin(), state->cameras[c].params.end(), par.intrinsics(c));
  }
  for (int f = 0; f < num_frames; ++f) SetPose(state->rig_from_object[f], par.frame(f));
  for (const auto& [id, pose] : state->object_from_marker) SetPose(pose, par.marker(id));

  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::HuberLoss huber(2.0 * options.huber_px);
  PoseManifold pose_manifold;
  std::vector<std::unique_ptr<ceres::SubsetManifold>> subsets;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  std::vector<bool> frame_used(num_frames, false), cam_used(par.num_cameras, false);
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!state->detection_active[k] || !state->frame_posed[d.frame] || !DetectionMapped(*state, d))
      continue;
    // A corner behind the camera at the start would make Ceres abort the whole solve (its
    // initial evaluation fails): such a detection cannot be right, drop it.
    if (DetectionSquaredError(*state, d) < 0) {
      state->detection_active[k] = false;
      continue;
    }
    double* c = par.camera(d.camera);
    double* f = par.frame(d.frame);
    double* m = par.marker(d.marker);
    double* intr = par.intrinsics(d.camera);
    const CameraModel model = state->cameras[d.camera].model;
    if (options.refine_intrinsics) {
      auto* cost = new FreeIntrinsicsCost{model, d.side, {}};
      for (int l = 0; l < 4; ++l)
        cost->obs[2 * l] = d.corners[l].x(), cost->obs[2 * l + 1] = d.corners[l].y();
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<FreeIntrinsicsCost, 8, 7, 7, 7, 9>(cost), &huber, c, f, m,
          intr);
    } else {
      double obs[8];
      for (int l = 0; l < 4; ++l) obs[2 * l] = d.corners[l].x(), obs[2 * l + 1] = d.corners[l].y();
      problem.AddResidualBlock(
          new AnalyticDetectionCost(model, d.side, obs, state->cameras[d.camera].params,
                                    !free_size.empty() && free_size[k]),
          &huber, c, f, m);
    }
    if (!frame_used[d.frame]) {
      frame_used[d.frame] = true;
      problem.SetManifold(f, &pose_manifold);
      ordering->AddElementToGroup(f, 0);
    }
    cam_used[d.camera] = true;
  }
  if (problem.NumResidualBlocks() == 0) return 0;
  for (int ci = 0; ci < par.num_cameras; ++ci) {
    if (!cam_used[ci]) continue;
    double* c = par.camera(ci);
    problem.SetManifold(c, &pose_manifold);
    ordering->AddElementToGroup(c, 1);
    if (gauge.all_cameras_fixed || ci == gauge.reference_camera)
      problem.SetParameterBlockConstant(c);
    if (options.refine_intrinsics) {
      ordering->AddElementToGroup(par.intrinsics(ci), 1);
      std::vector<int> unused;
      const int nd = NumDistortionParams(state->cameras[ci].model);
      for (int i = 4 + nd; i < kNumIntrinsics; ++i) unused.push_back(i);
      if (!unused.empty()) {
        subsets.push_back(std::make_unique<ceres::SubsetManifold>(kNumIntrinsics, unused));
        problem.SetManifold(par.intrinsics(ci), subsets.back().get());
      }
    }
  }
  for (const auto& [id, index] : par.marker_index) {
    double* m = par.marker(id);
    if (!problem.HasParameterBlock(m)) continue;
    problem.SetManifold(m, &pose_manifold);
    ordering->AddElementToGroup(m, 1);
    if (gauge.fixed_markers.count(id)) problem.SetParameterBlockConstant(m);
  }

  ceres::Solver::Options so;
  so.linear_solver_type = kLinearSolver;
  so.linear_solver_ordering = ordering;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = options.function_tolerance;
  so.num_threads = options.num_threads;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  *report = summary.BriefReport() + (summary.IsSolutionUsable() ? "" : " " + summary.message);

  for (int c = 0; c < par.num_cameras; ++c) {
    if (!cam_used[c]) continue;
    state->camera_from_rig[c] = GetPose(par.camera(c));
    if (options.refine_intrinsics)
      std::copy(par.intrinsics(c), par.intrinsics(c) + kNumIntrinsics,
                state->cameras[c].params.begin());
  }
  for (int f = 0; f < num_frames; ++f)
    if (frame_used[f]) state->rig_from_object[f] = GetPose(par.frame(f));
  for (const auto& [id, index] : par.marker_index)
    state->object_from_marker[id] = GetPose(par.marker(id));
  return static_cast<int>(summary.iterations.size());
}

}  // namespace

ceres::CostFunction* MakeDetectionCost(const Detection& d, const Camera& camera, bool analytic,
                                       bool free_size) {
  double obs[8];
  for (int l = 0; l < 4; ++l) obs[2 * l] = d.corners[l].x(), obs[2 * l + 1] = d.corners[l].y();
  assert(analytic || !free_size);
  if (analytic)
    return new AnalyticDetectionCost(camera.model, d.side, obs, camera.params, free_size);
  auto* cost = new FixedIntrinsicsCost{camera.model, d.side, {}, camera.params};
  std::copy(obs, obs + 8, cost->obs);
  return new ceres::AutoDiffCostFunction<FixedIntrinsicsCost, 8, 7, 7, 7>(cost);
}

double StateRmsPx(const MapState& state, const HypothesisSet& hyps) {
  double sum = 0.0;
  long n = 0;
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!state.detection_active[k] || !state.frame_posed[d.frame] || !DetectionMapped(state, d))
      continue;
    const double e = DetectionSquaredError(state, d);
    if (e < 0) continue;
    sum += e;
    n += 4;
  }
  return n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

BundleSummary RunBundle(const HypothesisSet& hyps, int reference_camera, int reference_marker,
                        const MapperOptions& options, MapState* state) {
  BundleGauge gauge;
  gauge.reference_camera = reference_camera;
  gauge.fixed_markers.insert(reference_marker);
  return RunBundle(hyps, gauge, options, state);
}

namespace {

// Angle between a detection's marker normal and its line of sight under the current state.
double ViewAngleDeg(const MapState& s, const Detection& d) {
  const Rigid3d camera_from_marker =
      s.camera_from_rig[d.camera] * s.rig_from_object[d.frame] * s.object_from_marker.at(d.marker);
  const Eigen::Vector3d n = camera_from_marker.rotation * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d p = camera_from_marker.translation.normalized();
  return std::acos(std::min(1.0, std::abs(n.dot(p)))) * 180.0 / M_PI;
}

// The steep detections (options.max_view_angle_deg) to fit with a free size where enough others
// keep theirs: in their frame >= 2 (one small marker alone may not fix the frame's rotation), in
// their camera kMinCameraKept and for their marker min_marker_observations; otherwise that frame's,
// camera's or marker's steep detections all stay. Empty when the option is off.
std::vector<bool> SteepViews(const HypothesisSet& hyps, const MapperOptions& options,
                             const MapState& state, int* count) {
  *count = 0;
  if (!(options.max_view_angle_deg > 0.0) || options.refine_intrinsics) return {};
  constexpr int kMinCameraKept = 30;  // 120 corners: a camera pose from tens of markers
  std::map<int, int> frame_keep, camera_keep, marker_keep;
  std::vector<size_t> steep;
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!state.detection_active[k] || !state.frame_posed[d.frame] || !DetectionMapped(state, d))
      continue;
    if (ViewAngleDeg(state, d) > options.max_view_angle_deg) {
      steep.push_back(k);
    } else {
      ++frame_keep[d.frame], ++camera_keep[d.camera], ++marker_keep[d.marker];
    }
  }
  std::vector<bool> out(hyps.detections.size(), false);
  for (size_t k : steep) {
    const Detection& d = hyps.detections[k];
    if (frame_keep[d.frame] < 2 || camera_keep[d.camera] < kMinCameraKept ||
        marker_keep[d.marker] < options.min_marker_observations)
      continue;
    out[k] = true;
    ++*count;
  }
  return out;
}

}  // namespace

BundleSummary RunBundle(const HypothesisSet& hyps, const BundleGauge& gauge,
                        const MapperOptions& options, MapState* state) {
  BundleSummary out;
  out.initial_rms_px = StateRmsPx(*state, hyps);
  out.iterations = Solve(hyps, gauge, options, {}, state, &out.report);
  // The steep views are judged on the solved poses, not the initial ones: judged on the initial
  // poses and fitted size-free from the first solve, Bayer-demosaiced renders at 1.3 m ended 27 mm
  // off instead of 3.5 (bench_imaging): a wrong initial pose frees the wrong detections.
  const std::vector<bool> steep = SteepViews(hyps, options, *state, &out.steep);

  // Outlier pass: drop detections far above both the loss scale and the typical residual.
  std::vector<std::pair<size_t, double>> rms;
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!state->detection_active[k] || !state->frame_posed[d.frame] || !DetectionMapped(*state, d))
      continue;
    const double e = DetectionSquaredError(*state, d);
    rms.push_back({k, e < 0 ? std::numeric_limits<double>::infinity() : std::sqrt(e / 4.0)});
  }
  if (!rms.empty()) {
    std::vector<double> v;
    for (const auto& r : rms) v.push_back(r.second);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    const double threshold = std::max(3.0 * options.huber_px, 5.0 * v[v.size() / 2]);
    for (const auto& [k, r] : rms)
      if (!(r <= threshold)) {
        state->detection_active[k] = false;
        ++out.outliers;
      }
  }
  if (out.outliers > 0 || out.steep > 0)
    out.iterations += Solve(hyps, gauge, options, steep, state, &out.report);
  out.final_rms_px = StateRmsPx(*state, hyps);
  out.converged = out.report.find("CONVERGENCE") != std::string::npos;
  return out;
}

}  // namespace mct::mapping
