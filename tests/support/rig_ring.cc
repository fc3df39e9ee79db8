// tests/support/rig_ring.h: the synthetic rings and sessions.
#include "tests/support/rig_ring.h"

namespace mct::synth {

Rigid3d Rotation(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, axis.normalized())), t);
}

NamedPoses World(int n, double r, double lift) {
  NamedPoses world;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Eigen::Vector3d c(r * std::cos(a), lift * (i % 2), r * std::sin(a));
    // z towards the centre, y down.
    const Eigen::Vector3d z = -c.normalized(), y(0, 1, 0);
    const Eigen::Vector3d x = y.cross(z).normalized();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    world.emplace_back("cam" + std::to_string(i), Rigid3d::FromMatrix(R, c));
  }
  return world;
}

NamedPoses InFrameOf(NamedPoses world, int reference) {
  const Rigid3d rig_from_world = world[reference].second.Inverse();
  for (auto& [id, p] : world) p = rig_from_world * p;
  return world;
}

NamedPoses Biased(NamedPoses world, const std::vector<double>& bias, std::mt19937_64* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const double angle = 0.5 * kNoisePx / kFocalPx;
  for (size_t i = 0; i < world.size(); ++i) {
    Rigid3d& p = world[i].second;
    const double z = p.translation.norm();
    const Eigen::Vector3d aa(n(*rng), n(*rng), n(*rng)), lateral(n(*rng), n(*rng), 0.0);
    p = p * Rigid3d::FromAngleAxis(aa * angle,
                                   lateral * angle * z + Eigen::Vector3d(0, 0, bias[i] * z));
  }
  return world;
}

std::vector<double> Uniform(int n, double half, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-half, half);
  std::vector<double> v(n);
  for (double& x : v) x = u(*rng);
  return v;
}

PoseGeometry SessionOf(const NamedPoses& world, int frame_sets, double sigma_px,
                       std::mt19937_64* rng) {
  PoseGeometry g;
  for (const auto& [id, p] : world) g.cameras.push_back({p, kFocalPx, sigma_px});
  for (int m = 0; m < 8; ++m) {
    const double face = M_PI / 2 * (m / 2), up = m % 2 ? 0.015 : -0.015;
    const Eigen::Vector3d normal(std::sin(face), 0.0, std::cos(face));
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(face, Eigen::Vector3d::UnitY()).toRotationMatrix();  // z -> normal
    g.markers.push_back(
        {Rigid3d::FromMatrix(r, 0.03 * normal + Eigen::Vector3d(0, up, 0)), 0.025, m == 0});
  }
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int f = 0; f < frame_sets; ++f) {
    PoseGeometry::FrameSet set;
    set.rig_from_object = Rigid3d(
        Eigen::Quaterniond(Eigen::AngleAxisd(35.0 * kDeg * u(*rng), Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(10.0 * kDeg * u(*rng), Eigen::Vector3d::UnitX())),
        0.05 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng)));
    for (size_t c = 0; c < g.cameras.size(); ++c)
      for (size_t m = 0; m < g.markers.size(); ++m) {
        const Rigid3d c_from_marker = g.cameras[c].rig_from_camera.Inverse() * set.rig_from_object *
                                      g.markers[m].object_from_marker;
        const Eigen::Vector3d normal = c_from_marker.rotation * Eigen::Vector3d::UnitZ();
        if (-normal.dot(c_from_marker.translation.normalized()) > 0.5)
          set.seen.push_back({static_cast<int>(c), static_cast<int>(m)});
      }
    g.frame_sets.push_back(set);
  }
  return g;
}

Rigid3d AboutSight(const Rigid3d& p, const Eigen::Vector3d& across, double deg) {
  const Eigen::Vector3d c(0, 0, p.translation.norm());
  const Rigid3d turn(Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, across.normalized())),
                     Eigen::Vector3d::Zero());
  return p * Rigid3d(Eigen::Quaterniond::Identity(), c) * turn *
         Rigid3d(Eigen::Quaterniond::Identity(), -c);
}

}  // namespace mct::synth
