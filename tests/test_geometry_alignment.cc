// The consensus alignment of two estimates of a rig (core/geometry/frame_alignment.h): cameras
// moved between two calibrations (the reference camera among them) are found, the others keep
// the previous frame to within their estimation noise, and a rig that cannot tell is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/geometry/frame_alignment.h"

namespace mct {
namespace {

constexpr double kDeg = M_PI / 180.0;

Rigid3d Rotation(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, axis.normalized())), t);
}

// n cameras on a circle of radius 1.5 m looking at its centre, camera 0 at the origin frame.
NamedPoses Ring(int n) {
  NamedPoses world;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Eigen::Vector3d c(1.5 * std::cos(a), 0.2 * (i % 2), 1.5 * std::sin(a));
    // z towards the centre, y down.
    const Eigen::Vector3d z = -c.normalized(), y(0, 1, 0);
    const Eigen::Vector3d x = y.cross(z).normalized();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    world.emplace_back("cam" + std::to_string(i), Rigid3d::FromMatrix(R, c));
  }
  const Rigid3d rig_from_world = world[0].second.Inverse();
  for (auto& [id, p] : world) p = rig_from_world * p;
  return world;
}

// An estimate: expressed in camera `reference`'s true frame (a recalibration's own rig frame),
// then every pose perturbed by Gaussian noise (sigma_m, sigma_deg per axis).
NamedPoses Estimate(NamedPoses truth, int reference, double sigma_m, double sigma_deg,
                    std::mt19937_64* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Rigid3d new_from_old = truth[reference].second.Inverse();
  for (auto& [id, p] : truth) p = new_from_old * p;
  for (auto& [id, p] : truth) {
    const Eigen::Vector3d aa(n(*rng), n(*rng), n(*rng)), dt(n(*rng), n(*rng), n(*rng));
    p = p * Rigid3d::FromAngleAxis(aa * sigma_deg * kDeg, dt * sigma_m);
  }
  return truth;
}

TEST(FrameAlignment, FindsMovedCamerasAndKeepsTheFrame) {
  std::mt19937_64 rng(7);
  // Each estimate's noise per axis: the frame error is about this over sqrt(agreeing cameras).
  const double sigma_m = 0.00002, sigma_deg = 0.001;
  FrameAlignmentOptions o;
  o.tolerance = {0.001, 0.1 * kDeg};  // well above the noise, well below the moves
  int cases = 0;
  double worst_t = 0.0, worst_r = 0.0;
  for (int n : {4, 5, 6}) {
    const NamedPoses before = Ring(n);
    // One or two cameras moved, the reference camera (0) among them or not; the new estimate
    // in the frame of a camera that may itself have moved.
    const std::vector<std::vector<int>> moved_sets =
        n == 4 ? std::vector<std::vector<int>>{{0}, {2}, {0, 3}}
               : std::vector<std::vector<int>>{{0}, {2}, {0, 3}, {1, 4}};
    for (const auto& moved : moved_sets) {
      for (int reference : {0, 1}) {
        NamedPoses after = before;
        for (int k : moved)
          after[k].second = after[k].second *
                            Rotation(1.0 + 0.3 * k, {1, 2, 0.5 * k}, {0.010, -0.004 * k, 0.002});
        const NamedPoses prev = Estimate(before, 0, sigma_m, sigma_deg, &rng);
        const NamedPoses cur = Estimate(after, reference, sigma_m, sigma_deg, &rng);
        const FrameAlignment a = AlignFrames(prev, cur, o);
        ++cases;
        ASSERT_EQ(a.consensus, Consensus::kUnique) << "n " << n << " ref " << reference;
        EXPECT_EQ(a.agreeing, n - static_cast<int>(moved.size()));
        for (int i = 0; i < n; ++i) {
          const bool is_moved = std::find(moved.begin(), moved.end(), i) != moved.end();
          EXPECT_EQ(a.items[i].agrees, !is_moved) << "camera " << i << " n " << n;
          if (is_moved) {
            EXPECT_GT(a.items[i].aligned_translation_m, 0.009);
          }
        }
        // The world frame: the true current_from_previous is cur's rig frame from the old one,
        // i.e. (after[reference])^-1 in the old truth frame.
        const Rigid3d truth = after[reference].second.Inverse();
        const Rigid3d err = truth.Inverse() * a.current_from_previous;
        // Translation error at the cameras (the lever), not only at the origin.
        double t_err = 0.0;
        for (const auto& [id, p] : before)
          t_err = std::max(t_err, (err * p.translation - p.translation).norm());
        worst_t = std::max(worst_t, t_err);
        worst_r = std::max(worst_r, RotationAngleBetween(err, Rigid3d()));
      }
    }
  }
  RecordProperty("cases", cases);
  RecordProperty("worst_frame_mm", std::to_string(worst_t * 1e3));
  RecordProperty("worst_frame_deg", std::to_string(worst_r / kDeg));
  std::printf("%d cases: world frame kept to %.4f mm, %.5f deg (worst)\n", cases, worst_t * 1e3,
              worst_r / kDeg);
  EXPECT_LT(worst_t, 0.0001);
  EXPECT_LT(worst_r, 0.01 * kDeg);
}

TEST(FrameAlignment, TwoCamerasThatDisagreeAreRefused) {
  const NamedPoses before = Ring(2);
  NamedPoses after = before;
  after[1].second = after[1].second * Rotation(2.0, {0, 1, 0}, {0.02, 0, 0});
  const FrameAlignment a = AlignFrames(before, after);
  EXPECT_EQ(a.consensus, Consensus::kNone);
  EXPECT_FALSE(a.Usable());
  // Two that agree are a consensus; one alone is only "single".
  EXPECT_EQ(AlignFrames(before, before).consensus, Consensus::kUnique);
  EXPECT_EQ(AlignFrames({before[0]}, {after[0]}).consensus, Consensus::kSingle);
  // The user may say which did not move.
  FrameAlignmentOptions o;
  o.align_on = {"cam0"};
  const FrameAlignment g = AlignFrames(before, after, o);
  EXPECT_EQ(g.consensus, Consensus::kGiven);
  EXPECT_NEAR(g.items[1].aligned_translation_m, 0.02, 1e-9);
}

TEST(FrameAlignment, TwoAgainstTwoIsAmbiguous) {
  const NamedPoses before = Ring(4);
  NamedPoses after = before;
  const Rigid3d bump = Rotation(1.5, {0, 1, 0}, {0.01, 0, 0});
  after[2].second = bump * after[2].second;  // cam2 and cam3 moved together
  after[3].second = bump * after[3].second;
  const FrameAlignment a = AlignFrames(before, after);
  EXPECT_EQ(a.consensus, Consensus::kAmbiguous);
  EXPECT_EQ(a.agreeing, 2);
  EXPECT_EQ(a.rival, 2);
}

TEST(FrameAlignment, PerItemToleranceDecides) {
  const NamedPoses before = Ring(4);
  NamedPoses after = before;
  after[1].second = after[1].second * Rigid3d(Eigen::Quaterniond::Identity(), {0.002, 0, 0});
  FrameAlignmentOptions o;
  EXPECT_FALSE(AlignFrames(before, after, o).items[1].agrees);  // 2 mm > 1 mm
  o.per_item["cam1"] = {0.003, 0.1 * kDeg};
  EXPECT_TRUE(AlignFrames(before, after, o).items[1].agrees);
  o.per_item["cam1"].translation_m = -1.0;
  EXPECT_FALSE(o.Check(nullptr));
}

}  // namespace
}  // namespace mct
