// Cross-camera transfer error and trajectory reprojection (see transfer.h). Single-camera object
// pose: the best IPPE hypothesis of any one marker (scored on all corners), then Levenberg-
// Marquardt on all corners in pixels through the full camera model (left perturbation of R).
#include "core/evaluation/transfer.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <Eigen/Dense>

#include "core/markers/ippe.h"

namespace mct {

bool TransferOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (min_source_markers < 1) return fail("min_source_markers must be >= 1");
  if (!(max_source_rms_px >= 0.0)) return fail("max_source_rms_px must be >= 0");
  if (max_iterations < 0) return fail("max_iterations must be >= 0");
  return true;
}

PixelErrorStats ComputePixelErrorStats(std::vector<double> e) {
  PixelErrorStats s;
  s.count = static_cast<int>(e.size());
  if (e.empty()) return s;
  std::sort(e.begin(), e.end());
  // Nearest-rank quantiles on the sorted list (the median of an even count is the mean of two).
  const size_t n = e.size();
  s.median_px = n % 2 ? e[n / 2] : 0.5 * (e[n / 2 - 1] + e[n / 2]);
  s.p90_px = e[std::min(n - 1, static_cast<size_t>(std::ceil(0.9 * n)) - 1)];
  double sum = 0.0;
  for (double v : e) sum += v;
  s.mean_px = sum / n;
  s.max_px = e.back();
  return s;
}

namespace {

// One detected corner with its point in the object frame.
struct Correspondence {
  Eigen::Vector3d object_point;
  Eigen::Vector2d pixel;
};

const RigidObject* FindObject(const Calibration& cal, const std::string& id) {
  for (const auto& o : cal.objects)
    if (id.empty() || o.id == id) return &o;
  return nullptr;
}

double MarkerSide(const MarkerPlacement& m, const DetectionSession& s) {
  return m.size > 0.0 ? m.size : s.MarkerSize(m.id);
}

// Squared pixel error of every correspondence (a large constant when not projectable).
double Cost(const Camera& cam, const Rigid3d& cam_from_obj, const std::vector<Correspondence>& c,
            double cap_sq) {
  double cost = 0.0;
  for (const auto& k : c) {
    Eigen::Vector2d uv;
    const double e =
        Project(cam, cam_from_obj * k.object_point, &uv) ? (uv - k.pixel).squaredNorm() : cap_sq;
    cost += std::min(e, cap_sq);
  }
  return cost;
}

// Levenberg-Marquardt on the pose; R <- exp(w) R, t <- t + dt.
Rigid3d RefinePose(const Camera& cam, Rigid3d pose, const std::vector<Correspondence>& c,
                   int max_iterations) {
  constexpr double kNoCap = 1e300;
  double cost = Cost(cam, pose, c, kNoCap);
  double lambda = 1e-3;
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    for (const auto& k : c) {
      const Eigen::Vector3d rp = pose.rotation * k.object_point;
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> dp;
      if (!ProjectWithJacobian(cam, rp + pose.translation, &uv, &dp)) continue;
      Eigen::Matrix<double, 3, 6> dpose;
      dpose.leftCols<3>() << 0, rp.z(), -rp.y(), -rp.z(), 0, rp.x(), rp.y(), -rp.x(), 0;
      dpose.rightCols<3>().setIdentity();
      const Eigen::Matrix<double, 2, 6> J = dp * dpose;
      H += J.transpose() * J;
      g += J.transpose() * (uv - k.pixel);
    }
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      Eigen::Matrix<double, 6, 6> A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 6, 1> d = A.ldlt().solve(-g);
      Rigid3d cand(
          Rigid3d::FromAngleAxis(d.head<3>(), Eigen::Vector3d::Zero()).rotation * pose.rotation,
          pose.translation + d.tail<3>());
      cand.rotation.normalize();
      const double cand_cost = Cost(cam, cand, c, kNoCap);
      if (cand_cost < cost) {
        const bool converged = cost - cand_cost < 1e-12 * (1.0 + cost);
        pose = cand;
        cost = cand_cost;
        lambda = std::max(lambda * 0.1, 1e-9);
        improved = true;
        if (converged) return pose;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;
  }
  return pose;
}

struct SourcePose {
  Rigid3d camera_from_object;
  double rms_px = 0.0;
};

// Object pose from one camera: the IPPE hypothesis (of any marker) that best explains all
// corners (truncated cost, so one bad marker does not decide), then refined on all corners.
std::optional<SourcePose> PoseFromOneCamera(const Camera& cam, const RigidObject& obj,
                                            const DetectionSession& session,
                                            const std::vector<MarkerObservation>& obs,
                                            const std::vector<Correspondence>& c,
                                            const TransferOptions& options) {
  std::optional<Rigid3d> best;
  double best_cost = 0.0;
  constexpr double kCapSq = 20.0 * 20.0;
  for (const auto& o : obs) {
    const MarkerPlacement* m = obj.Find(o.id);
    if (!m || (!options.marker_ids.empty() && !options.marker_ids.count(o.id))) continue;
    auto h = SolveMarkerPose(cam, o.corners, MarkerSide(*m, session));
    if (!h) continue;
    for (int i = 0; i < h->num_solutions; ++i) {
      const Rigid3d cand = h->camera_from_marker[i] * m->object_from_marker.Inverse();
      const double cost = Cost(cam, cand, c, kCapSq);
      if (!best || cost < best_cost) {
        best = cand;
        best_cost = cost;
      }
    }
  }
  if (!best) return std::nullopt;
  SourcePose p;
  p.camera_from_object = RefinePose(cam, *best, c, options.max_iterations);
  p.rms_px = std::sqrt(Cost(cam, p.camera_from_object, c, 1e300) / c.size());
  return p;
}

std::vector<Correspondence> LayoutCorrespondences(const RigidObject& obj,
                                                  const DetectionSession& session,
                                                  const std::vector<MarkerObservation>& obs,
                                                  const std::set<int>& only, int* markers,
                                                  int* ignored) {
  std::vector<Correspondence> c;
  *markers = 0;
  for (const auto& o : obs) {
    const MarkerPlacement* m = obj.Find(o.id);
    if (!m || (!only.empty() && !only.count(o.id))) {
      ++*ignored;
      continue;
    }
    ++*markers;
    const auto corners = MarkerCorners(MarkerSide(*m, session));
    for (int i = 0; i < 4; ++i) c.push_back({m->object_from_marker * corners[i], o.corners[i]});
  }
  return c;
}

// Session camera i -> index into calibration.cameras.
Result<std::vector<int>> MatchCameras(const Calibration& cal, const DetectionSession& s) {
  std::vector<int> idx;
  for (const auto& c : s.cameras) {
    const int k = cal.CameraIndex(c.id);
    if (k < 0)
      return MakeError("camera '" + c.id + "' of the detections is not in the calibration");
    idx.push_back(k);
  }
  return idx;
}

}  // namespace

Result<TransferErrorSummary> CrossCameraTransferError(const Calibration& cal,
                                                      const DetectionSession& session,
                                                      const TransferOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError("transfer options: " + why);
  const RigidObject* obj = FindObject(cal, options.object_id);
  if (!obj) return MakeError("calibration has no object '" + options.object_id + "'");
  auto match = MatchCameras(cal, session);
  if (!match.ok()) return match.error();
  const std::vector<int>& cam_index = *match;
  const int n = static_cast<int>(session.cameras.size());

  TransferErrorSummary out;
  std::vector<double> all, source;
  std::map<std::pair<std::string, std::string>, std::vector<double>> pairs;
  for (const auto& fs : session.frames) {
    std::vector<std::vector<Correspondence>> corr(n);
    std::vector<int> markers(n, 0);
    int seeing = 0;
    for (int i = 0; i < n && i < static_cast<int>(fs.cameras.size()); ++i) {
      corr[i] = LayoutCorrespondences(*obj, session, fs.cameras[i], options.marker_ids, &markers[i],
                                      &out.detections_ignored);
      if (markers[i] > 0) ++seeing;
    }
    if (seeing < 2) continue;
    ++out.frame_sets;
    for (int a = 0; a < n; ++a) {
      if (markers[a] == 0) continue;
      const CalibratedCamera& ca = cal.cameras[cam_index[a]];
      std::optional<SourcePose> pose;
      if (markers[a] >= options.min_source_markers)
        pose = PoseFromOneCamera(ca.camera, *obj, session, fs.cameras[a], corr[a], options);
      if (pose && options.max_source_rms_px > 0.0 && pose->rms_px > options.max_source_rms_px)
        pose.reset();
      if (!pose) {
        ++out.source_poses_rejected;
        continue;
      }
      source.push_back(pose->rms_px);
      const Rigid3d rig_from_object = ca.rig_from_camera * pose->camera_from_object;
      for (int b = 0; b < n; ++b) {
        if (b == a || markers[b] == 0) continue;
        const CalibratedCamera& cb = cal.cameras[cam_index[b]];
        const Rigid3d b_from_object = cb.rig_from_camera.Inverse() * rig_from_object;
        ++out.transfers;
        auto& pair_errors = pairs[{ca.camera.id, cb.camera.id}];
        for (const auto& k : corr[b]) {
          Eigen::Vector2d uv;
          if (!Project(cb.camera, b_from_object * k.object_point, &uv)) {
            ++out.corners_not_projected;
            continue;
          }
          const double e = (uv - k.pixel).norm();
          all.push_back(e);
          pair_errors.push_back(e);
        }
      }
    }
  }
  out.all = ComputePixelErrorStats(std::move(all));
  out.median_px = out.all.median_px;
  out.p90_px = out.all.p90_px;
  out.mean_px = out.all.mean_px;
  out.corners = out.all.count;
  out.source_fit = ComputePixelErrorStats(std::move(source));
  for (auto& [key, e] : pairs) out.per_pair[key] = ComputePixelErrorStats(std::move(e));
  if (out.corners == 0)
    return MakeError("no frame set where two calibrated cameras both see the object '" + obj->id +
                     "'");
  return out;
}

Result<ReprojectionSummary> ReprojectTrajectory(const Calibration& cal,
                                                const std::vector<TrajectoryRow>& trajectory,
                                                const DetectionSession& session,
                                                const std::string& object_id) {
  const RigidObject* obj = FindObject(cal, object_id);
  if (!obj) return MakeError("calibration has no object '" + object_id + "'");
  auto match = MatchCameras(cal, session);
  if (!match.ok()) return match.error();
  std::map<int64_t, const FrameSet*> by_frame;
  for (const auto& f : session.frames) by_frame[f.frame] = &f;

  ReprojectionSummary out;
  std::vector<double> all;
  std::map<std::string, std::vector<double>> per_camera;
  for (const auto& row : trajectory) {
    if (row.object != obj->id) continue;
    auto it = by_frame.find(row.frame);
    if (it == by_frame.end()) continue;
    ++out.frames;
    const FrameSet& fs = *it->second;
    for (size_t i = 0; i < fs.cameras.size() && i < match->size(); ++i) {
      const CalibratedCamera& cc = cal.cameras[(*match)[i]];
      const Rigid3d cam_from_object = cc.rig_from_camera.Inverse() * row.rig_from_object;
      auto& errors = per_camera[cc.camera.id];
      for (const auto& o : fs.cameras[i]) {
        const MarkerPlacement* m = obj->Find(o.id);
        if (!m) continue;
        const auto corners = MarkerCorners(MarkerSide(*m, session));
        for (int k = 0; k < 4; ++k) {
          Eigen::Vector2d uv;
          if (!Project(cc.camera, cam_from_object * (m->object_from_marker * corners[k]), &uv))
            continue;
          const double e = (uv - o.corners[k]).norm();
          errors.push_back(e);
          all.push_back(e);
        }
      }
    }
  }
  out.all = ComputePixelErrorStats(std::move(all));
  for (auto& [id, e] : per_camera) out.per_camera[id] = ComputePixelErrorStats(std::move(e));
  return out;
}

double MaxCentreDistanceFromPlane(const RigidObject& object) {
  const int n = static_cast<int>(object.markers.size());
  if (n < 4) return 0.0;  // three points are always coplanar
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& m : object.markers) mean += m.object_from_marker.translation;
  mean /= n;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& m : object.markers) {
    const Eigen::Vector3d d = m.object_from_marker.translation - mean;
    scatter += d * d.transpose();
  }
  // Plane normal = eigenvector of the smallest eigenvalue (Eigen sorts them ascending).
  const Eigen::Vector3d normal =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
  double worst = 0.0;
  for (const auto& m : object.markers)
    worst = std::max(worst, std::abs(normal.dot(m.object_from_marker.translation - mean)));
  return worst;
}

}  // namespace mct
