// Candidate selection by reprojection over all cameras instead of the paper's medoid: with
// small markers most candidates can be flipped, and the medoid then follows the majority.
#include "core/mapping/frame_poses.h"

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "core/geometry/calibration.h"
#include "core/mapping/parallel.h"

namespace mct::mapping {
namespace {

// Huber rho of a squared residual norm; a corner behind the camera costs like a 1000 px error.
double Huber(double r2, double delta) {
  if (r2 <= delta * delta) return r2;
  return 2.0 * delta * std::sqrt(r2) - delta * delta;
}
constexpr double kBehindPx = 1000.0;

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

bool Usable(const MapState& s, const Detection& d, int k) {
  return s.detection_active[k] && DetectionMapped(s, d);
}

}  // namespace

std::vector<PoseObservation> FrameObservations(const MapState& state, const HypothesisSet& hyps,
                                               int frame, bool include_inactive) {
  std::vector<PoseObservation> out;
  for (int k = hyps.frame_begin[frame]; k < hyps.frame_begin[frame + 1]; ++k) {
    const Detection& d = hyps.detections[k];
    if (!(include_inactive ? DetectionMapped(state, d) : Usable(state, d, k))) continue;
    PoseObservation o;
    o.camera = &state.cameras[d.camera];
    o.camera_from_target = state.camera_from_rig[d.camera];
    o.R_ct = o.camera_from_target.rotation.toRotationMatrix();
    const Rigid3d& object_from_marker = state.object_from_marker.at(d.marker);
    const auto corners = MarkerCorners(d.side);
    for (int l = 0; l < 4; ++l) o.points[l] = object_from_marker * corners[l];
    o.observed = &d.corners;
    out.push_back(o);
  }
  return out;
}

double PoseCost(const std::vector<PoseObservation>& obs, const Rigid3d& rig_from_object,
                double delta, double stop_above) {
  double cost = 0.0;
  for (size_t i = 0; i < obs.size() && cost < stop_above; ++i) {
    const PoseObservation& o = obs[i];
    const Rigid3d camera_from_object = o.camera_from_target * rig_from_object;
    const Eigen::Matrix3d R = camera_from_object.rotation.toRotationMatrix();
    for (int l = 0; l < 4; ++l) {
      const Eigen::Vector3d p = R * o.points[l] + camera_from_object.translation;
      Eigen::Vector2d uv;
      if (!ProjectPoint(o.camera->model, o.camera->params.data(), p.data(), uv.data()))
        cost += Huber(kBehindPx * kBehindPx, delta);
      else
        cost += Huber((uv - (*o.observed)[l]).squaredNorm(), delta);
    }
  }
  return cost;
}

namespace {
// Projection of corner l of o at rig_from_object = pose (R_ro its rotation matrix) and its
// Jacobian w.r.t. [rotation about the object origin in rig axes, translation]; false if the
// corner does not project.
bool CornerJacobian(const PoseObservation& o, int l, const Eigen::Matrix3d& R_ro,
                    const Rigid3d& pose, Eigen::Vector2d* uv, Eigen::Matrix<double, 2, 6>* J) {
  const Eigen::Vector3d p_rig = R_ro * o.points[l] + pose.translation;
  Eigen::Matrix<double, 2, 3> J_p;
  if (!ProjectWithJacobian(*o.camera, o.R_ct * p_rig + o.camera_from_target.translation, uv, &J_p))
    return false;
  J->rightCols<3>() = J_p * o.R_ct;
  J->leftCols<3>() = -J->rightCols<3>() * Skew(p_rig);
  return true;
}
}  // namespace

Rigid3d RefinePose(const std::vector<PoseObservation>& obs, const Rigid3d& rig_from_object,
                   double delta, int iterations) {
  Rigid3d pose = rig_from_object;
  double cost = PoseCost(obs, pose, delta, std::numeric_limits<double>::max());
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    const Eigen::Matrix3d R_ro = pose.rotation.toRotationMatrix();
    for (const PoseObservation& o : obs) {
      for (int l = 0; l < 4; ++l) {
        Eigen::Vector2d uv;
        Eigen::Matrix<double, 2, 6> J;
        if (!CornerJacobian(o, l, R_ro, pose, &uv, &J)) continue;
        const Eigen::Vector2d r = uv - (*o.observed)[l];
        const double n = r.norm();
        const double w = n <= delta ? 1.0 : delta / n;  // IRLS weight of the Huber loss
        H += w * J.transpose() * J;
        g += w * J.transpose() * r;
      }
    }
    H.diagonal().array() += 1e-12 + 1e-9 * H.diagonal().array();
    const Eigen::Matrix<double, 6, 1> step = -H.ldlt().solve(g);
    if (!step.allFinite()) break;
    const Rigid3d delta_pose = Rigid3d::FromAngleAxis(step.head<3>(), step.tail<3>());
    const Rigid3d next((delta_pose.rotation * pose.rotation).normalized(),
                       delta_pose.rotation * pose.translation + delta_pose.translation);
    const double next_cost = PoseCost(obs, next, delta, std::numeric_limits<double>::max());
    if (!(next_cost <= cost)) break;
    const bool converged = cost - next_cost <= 1e-10 * (1.0 + cost);
    pose = next;
    cost = next_cost;
    if (converged) break;
  }
  return pose;
}

double FrameCost(const MapState& state, const HypothesisSet& hyps, int frame,
                 const Rigid3d& rig_from_object, double delta, double stop_above) {
  return PoseCost(FrameObservations(state, hyps, frame), rig_from_object, delta, stop_above);
}

Rigid3d RefineFramePose(const MapState& state, const HypothesisSet& hyps, int frame,
                        const Rigid3d& rig_from_object, double delta, int iterations) {
  return RefinePose(FrameObservations(state, hyps, frame), rig_from_object, delta, iterations);
}

double PoseRotationStdDeg(const std::vector<PoseObservation>& obs, const Rigid3d& pose,
                          double sigma_px) {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  const Eigen::Matrix3d R_ro = pose.rotation.toRotationMatrix();
  int corners = 0;
  for (const PoseObservation& o : obs)
    for (int l = 0; l < 4; ++l) {
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 6> J;
      if (!CornerJacobian(o, l, R_ro, pose, &uv, &J)) continue;
      H += J.transpose() * J;
      ++corners;
    }
  if (corners < 4) return std::numeric_limits<double>::infinity();
  Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(H);
  if (!lu.isInvertible()) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d cov = (sigma_px * sigma_px * lu.inverse()).topLeftCorner<3, 3>();
  const double max_var =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues().maxCoeff();
  return std::sqrt(std::max(0.0, max_var)) * 180.0 / M_PI;
}

namespace {

// The best candidate of frame f, refined; false if no detection of the frame is usable.
bool PoseFrame(const HypothesisSet& hyps, const MapState& state, int f, double huber_px,
               Rigid3d* pose) {
  const std::vector<PoseObservation> obs = FrameObservations(state, hyps, f);
  if (obs.empty()) return false;
  // Most confident candidates first, so that the early exit of Cost prunes the others.
  std::vector<std::pair<double, Rigid3d>> candidates;
  for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k) {
    const Detection& d = hyps.detections[k];
    if (!Usable(state, d, k)) continue;
    const Rigid3d rig_from_camera = state.camera_from_rig[d.camera].Inverse();
    const Rigid3d marker_from_object = state.object_from_marker.at(d.marker).Inverse();
    for (int h = 0; h < d.num_hypotheses; ++h)
      candidates.push_back({h == 0 ? d.ambiguity_ratio : 0.0,
                            rig_from_camera * d.camera_from_marker[h] * marker_from_object});
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  double best = std::numeric_limits<double>::infinity();
  Rigid3d best_pose;
  for (const auto& [ratio, candidate] : candidates) {
    const double c = PoseCost(obs, candidate, huber_px, best);
    if (c < best) {
      best = c;
      best_pose = candidate;
    }
  }
  *pose = RefinePose(obs, best_pose, huber_px, 5);
  return true;
}

}  // namespace

void InitFramePoses(const HypothesisSet& hyps, double huber_px, MapState* state,
                    std::map<std::string, int>* skipped, int threads) {
  const int num_frames = static_cast<int>(hyps.frame_begin.size()) - 1;
  // Frames are posed independently from the state's map and rig (frame_posed is a
  // std::vector<bool>: written here, after the threads).
  std::vector<char> posed(num_frames, 0);
  std::vector<Rigid3d> poses(num_frames);
  const MapState& st = *state;
  ForEachIndex(num_frames, threads,
               [&](int f) { posed[f] = PoseFrame(hyps, st, f, huber_px, &poses[f]); });
  state->frame_posed.assign(num_frames, false);
  state->rig_from_object = std::move(poses);
  for (int f = 0; f < num_frames; ++f) {
    state->frame_posed[f] = posed[f] != 0;
    if (!posed[f]) ++(*skipped)["frame: no detection of a mapped marker in a mapped camera"];
  }
}

}  // namespace mct::mapping
