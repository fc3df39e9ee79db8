#include "core/geometry/pose_information.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "core/geometry/calibration.h"

namespace mct {
namespace {

using Matrix26 = Eigen::Matrix<double, 2, 6>;

Eigen::Matrix3d CrossMatrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// A frame b perturbed on the right by (w, v) moves a point y of b, seen in frame c through the
// rotation c_from_b, by c_from_b (w x y + v).
Eigen::Matrix<double, 3, 6> Move(const Eigen::Matrix3d& c_from_b, const Eigen::Vector3d& y) {
  Eigen::Matrix<double, 3, 6> m;
  m << -c_from_b * CrossMatrix(y), c_from_b;
  return m;
}

// The bundle's information over the cameras (6 each, first) and the free markers, the frame sets'
// poses eliminated; nullopt when a camera saw nothing.
std::optional<Eigen::MatrixXd> ReducedInformation(const PoseGeometry& g) {
  const int nc = static_cast<int>(g.cameras.size());
  std::vector<int> column(g.markers.size(), -1);  // a free marker's first column
  int n = 6 * nc;
  for (size_t m = 0; m < g.markers.size(); ++m)
    if (!g.markers[m].fixed) column[m] = n, n += 6;
  if (nc == 0) return Eigen::MatrixXd();
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n, n);
  std::vector<bool> seen(nc, false);
  for (const PoseGeometry::FrameSet& f : g.frame_sets) {
    // The frame set's coupling with the cameras and markers it saw only (their columns in
    // `block`): a dense row over all of them would cost n^2 per frame set.
    Matrix6d hff = Matrix6d::Zero();
    std::vector<int> block;
    std::vector<Matrix6d> hfx;
    auto coupling = [&](int col) -> Matrix6d& {
      for (size_t i = 0; i < block.size(); ++i)
        if (block[i] == col) return hfx[i];
      block.push_back(col);
      hfx.push_back(Matrix6d::Zero());
      return hfx.back();
    };
    for (const PoseGeometry::Sighting& s : f.seen) {
      if (s.camera < 0 || s.camera >= nc || s.marker < 0 ||
          s.marker >= static_cast<int>(g.markers.size()))
        continue;
      const PinholeSensor& cam = g.cameras[s.camera];
      const MapMarker& marker = g.markers[s.marker];
      if (!(cam.focal_px > 0.0) || !(cam.sigma_px > 0.0)) continue;
      const Rigid3d c_from_object = cam.rig_from_camera.Inverse() * f.rig_from_object;
      const Rigid3d c_from_marker = c_from_object * marker.object_from_marker;
      const Eigen::Matrix3d rco = c_from_object.rotation.toRotationMatrix();
      const Eigen::Matrix3d rcm = c_from_marker.rotation.toRotationMatrix();
      for (const Eigen::Vector3d& x : MarkerCorners(marker.side_m)) {
        const Eigen::Vector3d q = c_from_marker * x;
        if (!(q.z() > 0.0)) continue;
        Eigen::Matrix<double, 2, 3> proj;
        proj << 1.0 / q.z(), 0.0, -q.x() / (q.z() * q.z()), 0.0, 1.0 / q.z(),
            -q.y() / (q.z() * q.z());
        proj *= cam.focal_px / cam.sigma_px;
        // The camera perturbed on the right moves its view of q by -(w x q + v).
        const Matrix26 jc = -proj * Move(Eigen::Matrix3d::Identity(), q);
        const Matrix26 jf = proj * Move(rco, marker.object_from_marker * x);
        const int cc = 6 * s.camera, cm = column[s.marker];
        h.block<6, 6>(cc, cc) += jc.transpose() * jc;
        hff += jf.transpose() * jf;
        coupling(cc) += jf.transpose() * jc;
        if (cm >= 0) {
          const Matrix26 jm = proj * Move(rcm, x);
          h.block<6, 6>(cm, cm) += jm.transpose() * jm;
          h.block<6, 6>(cc, cm) += jc.transpose() * jm;
          h.block<6, 6>(cm, cc) += jm.transpose() * jc;
          coupling(cm) += jf.transpose() * jm;
        }
        seen[s.camera] = true;
      }
    }
    // The frame set's pose eliminated: h -= hxf hff^-1 hfx.
    const Eigen::LDLT<Matrix6d> ff(hff);
    if (hff.isZero() || ff.info() != Eigen::Success || !ff.isPositive()) continue;
    std::vector<Matrix6d> solved;
    for (const Matrix6d& b : hfx) solved.push_back(ff.solve(b));
    for (size_t a = 0; a < block.size(); ++a)
      for (size_t b = 0; b < block.size(); ++b)
        h.block<6, 6>(block[a], block[b]).noalias() -= hfx[a].transpose() * solved[b];
  }
  for (int c = 0; c < nc; ++c)
    if (!seen[c]) return std::nullopt;
  return h;
}

}  // namespace

std::optional<Eigen::MatrixXd> CameraPoseCovariance(const PoseGeometry& g) {
  const int nc = static_cast<int>(g.cameras.size());
  if (nc == 0) return Eigen::MatrixXd();
  const auto reduced = ReducedInformation(g);
  if (!reduced) return std::nullopt;
  const Eigen::MatrixXd& h = *reduced;
  const int n = static_cast<int>(h.rows());
  // The rig's frame is 6 free directions (all cameras and all object poses moved together); any
  // other vanishing direction is a degenerate problem.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (h + h.transpose()));
  if (eig.info() != Eigen::Success) return std::nullopt;
  const Eigen::VectorXd& ev = eig.eigenvalues();
  const double top = ev(n - 1);
  if (!(top > 0.0) || (n > 6 && !(ev(6) > 1e-12 * top))) return std::nullopt;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(n);
  for (int i = 6; i < n; ++i) inv(i) = 1.0 / ev(i);
  const Eigen::MatrixXd rows = eig.eigenvectors().topRows(6 * nc);
  return Eigen::MatrixXd(rows * inv.asDiagonal() * rows.transpose());
}

std::optional<std::vector<Matrix6d>> CameraPoseCovarianceGivenOthers(const PoseGeometry& g) {
  const int nc = static_cast<int>(g.cameras.size());
  const auto reduced = ReducedInformation(g);
  if (!reduced) return std::nullopt;
  const Eigen::MatrixXd& h = *reduced;
  const int nm = static_cast<int>(h.rows()) - 6 * nc;
  // The markers eliminated (their information with the cameras' held apart).
  Eigen::MatrixXd cams = h.topLeftCorner(6 * nc, 6 * nc);
  if (nm > 0) {
    const Eigen::LDLT<Eigen::MatrixXd> mm(h.bottomRightCorner(nm, nm));
    if (mm.info() != Eigen::Success || !mm.isPositive()) return std::nullopt;
    cams -= h.topRightCorner(6 * nc, nm) * mm.solve(h.bottomLeftCorner(nm, 6 * nc));
  }
  std::vector<Matrix6d> out(nc);
  for (int c = 0; c < nc; ++c) {
    const Matrix6d own = cams.block<6, 6>(6 * c, 6 * c);
    const Eigen::LDLT<Matrix6d> ldlt(own);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return std::nullopt;
    out[c] = ldlt.solve(Matrix6d::Identity());
    if (!out[c].allFinite()) return std::nullopt;
  }
  return out;
}

PoseSpread SpreadOf(const Matrix6d& covariance, const Eigen::Vector3d& axis, double sight_m) {
  const Eigen::Vector3d a = axis.normalized();
  const Eigen::Vector3d u = a.unitOrthogonal(), w = a.cross(u);
  // The larger principal standard deviation of `cov` across a.
  auto across = [&](const Eigen::Matrix3d& cov) {
    Eigen::Matrix2d m;
    m << u.dot(cov * u), u.dot(cov * w), w.dot(cov * u), w.dot(cov * w);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> e(m);
    return std::sqrt(std::max(0.0, e.eigenvalues()(1)));
  };
  const Eigen::Matrix3d turn = covariance.topLeftCorner<3, 3>();
  // The camera perturbed by (w, v) sees the point s = sight_m a moved by -(w x s + v).
  const Eigen::Matrix<double, 3, 6> at = Move(Eigen::Matrix3d::Identity(), sight_m * a);
  const Eigen::Matrix3d point = at * covariance * at.transpose();
  PoseSpread p;
  p.about_rad = std::sqrt(std::max(0.0, a.dot(turn * a)));
  p.across_rad = across(turn);
  p.aside_m = across(point);
  p.along_m = std::sqrt(std::max(0.0, a.dot(point * a)));
  return p;
}

FrameTolerance ToleranceFromSpread(FrameTolerance tolerance, const PoseSpread& spread, double k,
                                   double floor_rad) {
  tolerance.rotation_rad = std::max(floor_rad, k * spread.about_rad);
  tolerance.tilt_rad = std::max(floor_rad, k * spread.across_rad);
  tolerance.translation_m = std::max(tolerance.translation_m, k * spread.aside_m);
  return tolerance;
}

}  // namespace mct
