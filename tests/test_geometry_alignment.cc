// The consensus alignment of two estimates of a rig (core/geometry/frame_alignment.h): cameras
// moved between two calibrations (the reference camera among them) are found, the others keep
// the previous frame to within their estimation noise, and a rig that cannot tell is refused.
// The turn tolerances from the data: tests/test_geometry_turns.cc.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/geometry/frame_alignment.h"
#include "tests/support/rig_ring.h"

namespace mct {
namespace {

using namespace synth;  // the rings (tests/support/rig_ring.h)

// n cameras on a circle of radius 1.5 m looking at its centre, camera 0 at the origin frame.
NamedPoses Ring(int n) { return InFrameOf(World(n), 0); }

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

// Two of five agree and the other three each moved their own way: more likely the tolerances
// are too tight for the recalibration than that most of the rig was bumped, so nothing is
// chosen; three of five is a majority and is kept.
TEST(FrameAlignment, AMinorityIsNotAConsensus) {
  const NamedPoses before = Ring(5);
  NamedPoses after = before;
  after[2].second = after[2].second * Rotation(1.5, {0, 1, 0}, {0.01, 0, 0});
  after[3].second = after[3].second * Rotation(2.0, {1, 0, 0}, {0, 0.015, 0});
  after[4].second = after[4].second * Rotation(1.0, {0, 0, 1}, {0, 0, -0.02});
  const FrameAlignment a = AlignFrames(before, after);
  EXPECT_EQ(a.consensus, Consensus::kMinority) << ConsensusName(a.consensus);
  EXPECT_EQ(a.agreeing, 2);
  EXPECT_FALSE(a.Usable());
  after[4] = before[4];  // now cam0, cam1 and cam4 agree: 3 of 5
  const FrameAlignment b = AlignFrames(before, after);
  EXPECT_EQ(b.consensus, Consensus::kUnique) << ConsensusName(b.consensus);
  EXPECT_EQ(b.agreeing, 3);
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

// --- A detector's corner size bias (docs/benchmarks.md, "The chain end to end on a short
// session"): a marker that looks a fraction b larger puts the camera b Z nearer along its line
// of sight in one calibration, and no residual shows it; measured per camera on the simulated
// service: +0.005, +0.069, +0.155, +0.211 %. The alignment judges that component against its
// own tolerance, the rotation and the lateral position stay tight.

// Tolerances of the paper-r0.9 rig's cameras (f = 520 px, corner noise 0.055 px) on each
// camera's own position: rotation 3 sqrt(2) sigma / f, lateral that times Z, along the line of
// sight (the optical axis here: the cameras look at the centre) 0.4 % of Z more; along_axis
// false: isotropic, as before. (`recalibrate --install` judges the point each camera looks at
// instead, with looser turns: EachCameraJudgedOnThePointItLooksAt below.)

FrameAlignmentOptions InstallLike(const NamedPoses& world, bool along_axis = true) {
  FrameAlignmentOptions o;
  const double rot = 3.0 * std::sqrt(2.0) * kNoisePx / kFocalPx;
  for (const auto& [id, p] : world) {
    const double z = p.translation.norm();
    o.per_item[id] = {rot * z, rot, along_axis ? rot * z + kSizeBias * z : 0.0,
                      Eigen::Vector3d::UnitZ()};
  }
  return o;
}

// An alignment's error where the object is (the world origin) and in rotation. prev and cur:
// the two estimates in the world (each expressed in the frame of its camera 0 / `reference`).
struct FrameErr {
  double m = 0.0, rad = 0.0;
};
FrameErr ErrorOf(const FrameAlignment& a, const NamedPoses& prev_world, const NamedPoses& cur_world,
                 int reference) {
  const Rigid3d truth = cur_world[reference].second.Inverse() * prev_world[0].second;
  const Eigen::Vector3d centre = prev_world[0].second.Inverse().translation;
  return {(a.current_from_previous * centre - truth * centre).norm(),
          RotationAngleBetween(a.current_from_previous, truth)};
}

TEST(FrameAlignment, CamerasAtTheirBiasedDepthsAreNotCalledMoved) {
  std::mt19937_64 rng(11);
  const NamedPoses world = World(5, 0.9, 0.27);  // paper-r0.9: 5 cameras, R 0.9 m, 0.3 R high
  const std::vector<double> measured = {-0.001, 0.00005, 0.00069, 0.00155, 0.00211};
  int isotropic_refused = 0, cases = 0;
  double worst_m = 0.0, worst_rad = 0.0, isotropic_m = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    // The installed calibration unbiased; the new one with the measured biases, then random
    // ones within +-0.21 % per camera.
    const std::vector<double> bias = trial == 0 ? measured : Uniform(5, 0.0021, &rng);
    const NamedPoses prev_world = Biased(world, std::vector<double>(5, 0.0), &rng);
    const NamedPoses cur_world = Biased(world, bias, &rng);
    for (int reference : {0, 2}) {
      const NamedPoses prev = InFrameOf(prev_world, 0), cur = InFrameOf(cur_world, reference);
      const FrameAlignment a = AlignFrames(prev, cur, InstallLike(world));
      ++cases;
      ASSERT_EQ(a.consensus, Consensus::kUnique) << "trial " << trial << " ref " << reference;
      EXPECT_EQ(a.agreeing, 5) << "trial " << trial << " ref " << reference;
      const FrameErr e = ErrorOf(a, prev_world, cur_world, reference);
      worst_m = std::max(worst_m, e.m);
      worst_rad = std::max(worst_rad, e.rad);
      // Without the along-axis tolerance the same rig is (mostly) called moved: the test's
      // premise, that the bias exceeds the lateral tolerance.
      const FrameAlignment iso = AlignFrames(prev, cur, InstallLike(world, false));
      isotropic_refused += iso.agreeing < 5 ? 1 : 0;
      // Aligned on all five (given) with their depths weighted as the rest: the frame moves.
      FrameAlignmentOptions all = InstallLike(world, false);
      for (const auto& [id, p] : world) all.align_on.push_back(id);
      const FrameErr i = ErrorOf(AlignFrames(prev, cur, all), prev_world, cur_world, reference);
      isotropic_m = std::max(isotropic_m, i.m);
    }
  }
  std::printf(
      "%d cases: all 5 unmoved found, frame at the centre within %.3f mm, %.4f deg (worst); "
      "isotropic tolerances called a camera moved in %d, and a fit on all 5 weighting their "
      "depths as the rest put the frame up to %.3f mm off\n",
      cases, worst_m * 1e3, worst_rad / kDeg, isotropic_refused, isotropic_m * 1e3);
  EXPECT_GE(isotropic_refused, cases / 2);
  EXPECT_GT(isotropic_m, 2.0 * worst_m);
  EXPECT_LT(worst_m, 0.0002);  // the noise: a biased depth does not move the frame
  EXPECT_LT(worst_rad, 0.01 * kDeg);
}

TEST(FrameAlignment, AMoveAlongTheLineOfSightBeyondTheBiasIsFound) {
  std::mt19937_64 rng(12);
  const NamedPoses world = World(5, 1.0, 0.3);
  for (double mm : {15.0, -15.0}) {
    for (int reference : {0, 2}) {
      NamedPoses moved = world;  // cam2 15 mm nearer / further along its optical axis
      moved[2].second =
          moved[2].second * Rigid3d(Eigen::Quaterniond::Identity(), {0, 0, mm * 1e-3});
      const NamedPoses prev_world = Biased(world, Uniform(5, 0.0021, &rng), &rng);
      const NamedPoses cur_world = Biased(moved, Uniform(5, 0.0021, &rng), &rng);
      const FrameAlignment a = AlignFrames(InFrameOf(prev_world, 0),
                                           InFrameOf(cur_world, reference), InstallLike(world));
      ASSERT_EQ(a.consensus, Consensus::kUnique) << mm << " mm, ref " << reference;
      EXPECT_EQ(a.agreeing, 4);
      for (int i = 0; i < 5; ++i) EXPECT_EQ(a.items[i].agrees, i != 2) << "camera " << i;
      // Said as a move along its line of sight (the biases: up to 2 x 0.21 % of 1.04 m).
      EXPECT_NEAR(a.items[2].aligned_along_axis_m, mm * 1e-3, 0.0025) << mm;
      EXPECT_LT(a.items[2].aligned_lateral_m, 0.0005);
      EXPECT_FALSE(a.items[2].within);
    }
  }
}

TEST(FrameAlignment, TheMovedReferenceCameraIsFoundAmongBiasedDepths) {
  // daemon_bump's and cli.install's case: the reference camera cam0 moved 10 mm / 1 deg (the
  // sim hook's bump, tests/cli/move_camera.py), the new calibration in its frame.
  std::mt19937_64 rng(13);
  const NamedPoses world = World(5, 0.9, 0.27);
  const Rigid3d bump(
      Eigen::Quaterniond(Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d(1, 1, 0).normalized())),
      0.010 / std::sqrt(3.0) * Eigen::Vector3d(1, -1, 1));
  NamedPoses moved = world;
  moved[0].second = moved[0].second * bump;
  for (int trial = 0; trial < 10; ++trial) {
    const NamedPoses prev_world = Biased(world, std::vector<double>(5, 0.0), &rng);
    const NamedPoses cur_world =
        Biased(moved,
               trial == 0 ? std::vector<double>{-0.001, 0.00005, 0.00069, 0.00155, 0.00211}
                          : Uniform(5, 0.0021, &rng),
               &rng);
    const FrameAlignment a =
        AlignFrames(InFrameOf(prev_world, 0), InFrameOf(cur_world, 0), InstallLike(world));
    ASSERT_EQ(a.consensus, Consensus::kUnique) << "trial " << trial;
    EXPECT_EQ(a.agreeing, 4);
    EXPECT_FALSE(a.items[0].agrees);
    EXPECT_NEAR(a.items[0].aligned_translation_m, 0.010, 0.003);
    EXPECT_NEAR(a.items[0].aligned_rotation_rad, 1.0 * kDeg, 0.02 * kDeg);
    const FrameErr e = ErrorOf(a, prev_world, cur_world, 0);
    EXPECT_LT(e.m, 0.00015) << "trial " << trial;
    EXPECT_LT(e.rad, 0.01 * kDeg);
  }
}

TEST(FrameAlignment, TwoOfFourMovedAreFoundOrRefusedNeverTheWrongPair) {
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  auto direction = [&] { return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized(); };
  const NamedPoses world = World(4, 1.0, 0.3);
  int found = 0, refused = 0, wrong = 0, refused_together = 0, together_cases = 0;
  for (int trial = 0; trial < 120; ++trial) {
    // Which two moved (the reference camera among them or not), and how: each its own bump,
    // a translation only, or both one rigid bump together (a shelf knocked: then nothing tells
    // which pair moved).
    const int kind = trial % 3;
    const int first = static_cast<int>(u(rng) * 4) % 4;
    const std::vector<int> moved_ids = {first, (first + 1 + static_cast<int>(u(rng) * 3) % 3) % 4};
    NamedPoses after = world;
    const Rigid3d shared = Rigid3d::FromAngleAxis(direction() * (0.5 + 1.5 * u(rng)) * kDeg,
                                                  direction() * (0.008 + 0.012 * u(rng)));
    for (int k : moved_ids) {
      if (kind == 2) {
        after[k].second = shared * after[k].second;
        continue;
      }
      const double deg = kind == 1 ? 0.0 : 0.3 + 1.7 * u(rng);
      after[k].second =
          after[k].second *
          Rigid3d::FromAngleAxis(direction() * deg * kDeg, direction() * (0.008 + 0.012 * u(rng)));
    }
    const int reference = static_cast<int>(u(rng) * 4) % 4;
    const NamedPoses prev = InFrameOf(Biased(world, Uniform(4, 0.0021, &rng), &rng), 0);
    const NamedPoses cur = InFrameOf(Biased(after, Uniform(4, 0.0021, &rng), &rng), reference);
    const FrameAlignment a = AlignFrames(prev, cur, InstallLike(world));
    together_cases += kind == 2 ? 1 : 0;
    if (!a.Usable()) {
      ++refused;
      refused_together += kind == 2 ? 1 : 0;
      continue;
    }
    bool right = a.consensus == Consensus::kUnique && a.agreeing == 2;
    for (int i = 0; i < 4; ++i) {
      const bool is_moved = i == moved_ids[0] || i == moved_ids[1];
      right = right && a.items[i].agrees == !is_moved;
    }
    if (right)
      ++found;
    else
      ++wrong;
    EXPECT_TRUE(right) << "trial " << trial << " kind " << kind << " moved " << moved_ids[0] << ","
                       << moved_ids[1] << ": consensus " << ConsensusName(a.consensus) << " on "
                       << a.agreeing;
  }
  std::printf("two of four moved: %d found, %d refused (%d of %d moved together), %d wrong\n",
              found, refused, refused_together, together_cases, wrong);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(refused_together, together_cases);  // 2 against 2: ambiguous
  EXPECT_GT(found, 60);                         // the others are found, not all refused
}

TEST(FrameAlignment, EachCameraJudgedOnThePointItLooksAt) {
  // `recalibrate --install`'s tolerances (tools/install_calibration.h): the point each camera
  // looks at (Z along its axis) as it sees it, aside tight, nearer by the size bias; its turns
  // about its axis a Z / w and across it a Z / dz (w = 0.1 m, dz = 0.03 m of what it saw). On
  // the simulated service the unmoved cameras are off by a turn about that point (up to 0.1 deg,
  // 2 mm) and their biased depth, and see the point 0.01-0.04 mm aside.
  std::mt19937_64 rng(15);
  std::normal_distribution<double> n(0.0, 1.0);
  const NamedPoses world = World(5, 0.9, 0.27);
  const double a = 3.0 * std::sqrt(2.0) * kNoisePx / kFocalPx;
  FrameAlignmentOptions o;
  for (const auto& [id, p] : world) {
    const double z = p.translation.norm();
    FrameTolerance t;
    t.translation_m = a * z;
    t.along_axis_m = a * z + kSizeBias * z;
    t.rotation_rad = a * z / 0.1;
    t.tilt_rad = a * z / 0.03;
    t.sight_m = z;
    o.per_item[id] = t;
  }
  // A turn of `deg` about the axis `across` (camera frame) through the point z along the axis.
  auto about_sight = [](const Rigid3d& p, const Eigen::Vector3d& across, double deg) {
    const Eigen::Vector3d c(0, 0, p.translation.norm());
    const Rigid3d turn(Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, across.normalized())),
                       Eigen::Vector3d::Zero());
    return p * Rigid3d(Eigen::Quaterniond::Identity(), c) * turn *
           Rigid3d(Eigen::Quaterniond::Identity(), -c);
  };
  for (int trial = 0; trial < 10; ++trial) {
    NamedPoses cur_world = Biased(world, Uniform(5, 0.0021, &rng), &rng);
    for (auto& [id, p] : cur_world) p = about_sight(p, {n(rng), n(rng), 0.0}, 0.1);
    const NamedPoses prev_world = Biased(world, std::vector<double>(5, 0.0), &rng);
    const NamedPoses prev = InFrameOf(prev_world, 0);
    const FrameAlignment kept = AlignFrames(prev, InFrameOf(cur_world, 1), o);
    ASSERT_EQ(kept.consensus, Consensus::kUnique) << "trial " << trial;
    EXPECT_EQ(kept.agreeing, 5) << "trial " << trial;
    // Knocked about its mount by 1 deg (the point it looks at 16 mm aside), turned 2 deg about
    // its line of sight (the point in place), pushed 5 mm sideways: each found. At most two at
    // once: with three of five moved the two left would be a minority (refused).
    NamedPoses knocked = cur_world;
    knocked[0].second =
        knocked[0].second * Rigid3d::FromAngleAxis({0.0, 1.0 * kDeg, 0.0}, Eigen::Vector3d::Zero());
    knocked[2].second =
        knocked[2].second * Rigid3d::FromAngleAxis({0.0, 0.0, 2.0 * kDeg}, Eigen::Vector3d::Zero());
    const FrameAlignment found = AlignFrames(prev, InFrameOf(knocked, 1), o);
    ASSERT_EQ(found.consensus, Consensus::kUnique) << "trial " << trial;
    for (int i = 0; i < 5; ++i)
      EXPECT_EQ(found.items[i].agrees, i != 0 && i != 2) << "camera " << i << " trial " << trial;
    EXPECT_NEAR(found.items[0].aligned_lateral_m, 0.9 * std::sqrt(1.09) * 1.0 * kDeg, 0.002);
    NamedPoses pushed = cur_world;
    pushed[3].second = pushed[3].second * Rigid3d(Eigen::Quaterniond::Identity(), {0.005, 0, 0});
    const FrameAlignment side = AlignFrames(prev, InFrameOf(pushed, 1), o);
    ASSERT_EQ(side.consensus, Consensus::kUnique) << "trial " << trial;
    for (int i = 0; i < 5; ++i)
      EXPECT_EQ(side.items[i].agrees, i != 3) << "camera " << i << " trial " << trial;
    EXPECT_NEAR(found.items[2].aligned_roll_rad, 2.0 * kDeg, 0.05 * kDeg);
  }
}

}  // namespace
}  // namespace mct
