// Test helpers for the simulated rig.
#include "tests/support/sim_util.h"

#include <algorithm>

namespace mct::sim::testing {

bool MatchTruth(const std::vector<MarkerObservation>& visible, const MarkerObservation& o,
                double max_px, double* relative_size, double* mean_sq_px) {
  for (const auto& v : visible) {
    if (v.id != o.id) continue;
    double worst = 0.0, side = 0.0, measured = 0.0, sq = 0.0;
    for (int i = 0; i < 4; ++i) {
      worst = std::max(worst, (o.corners[i] - v.corners[i]).norm());
      sq += (o.corners[i] - v.corners[i]).squaredNorm();
      side += (v.corners[(i + 1) % 4] - v.corners[i]).norm();
      measured += (o.corners[(i + 1) % 4] - o.corners[i]).norm();
    }
    if (worst > max_px) continue;
    *relative_size = (measured - side) / side;
    if (mean_sq_px) *mean_sq_px = sq / 4;
    return true;
  }
  return false;
}

double MeanSidePx(const MarkerObservation& obs) {
  double sum = 0.0;
  for (int k = 0; k < 4; ++k) sum += (obs.corners[(k + 1) % 4] - obs.corners[k]).norm();
  return 0.25 * sum;
}

double MaxSidePx(const MarkerObservation& obs) {
  double m = 0.0;
  for (int k = 0; k < 4; ++k) m = std::max(m, (obs.corners[(k + 1) % 4] - obs.corners[k]).norm());
  return m;
}

Scene SingleCameraScene(const std::vector<MarkerPlacement>& markers) {
  Scene s;
  s.name = "single";
  s.num_frames = 2;
  s.fps = 30.0;
  s.seed = 7;
  CalibratedCamera c;
  c.camera.id = "cam0";
  c.camera.width = 640;
  c.camera.height = 480;
  c.camera.params = {500.0, 500.0, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  s.cameras.push_back(c);
  SimObject o;
  o.object.id = "object";
  o.object.markers = markers;
  o.object.reference_marker = markers.front().id;
  s.objects.push_back(o);
  return s;
}

MarkerPlacement MarkerFacing(int id, double size, const Eigen::Vector3d& center,
                             const Eigen::Vector3d& normal) {
  const Eigen::Vector3d z = normal.normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  return {id, size, Rigid3d::FromMatrix(R, center)};
}

}  // namespace mct::sim::testing
