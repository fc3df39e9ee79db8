// The turn tolerances from the data (core/geometry/pose_information.h, as
// tools/install_calibration.cc sets them): a pan or tilt about the point a camera looks at barely
// moves that point, so only the turn itself shows it, against the spread its corners imply.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/geometry/frame_alignment.h"
#include "core/geometry/pose_information.h"
#include "tests/support/rig_ring.h"

namespace mct {
namespace {

using namespace synth;  // the rings and sessions (tests/support/rig_ring.h)

TEST(FrameAlignment, PoseCovarianceFollowsTheNoiseAndTheData) {
  // The spread scales with the corner noise, shrinks as 1 / sqrt(frame sets), and a camera that
  // saw nothing leaves the problem degenerate (the tool then keeps the lever rule).
  std::mt19937_64 rng(17);
  const NamedPoses world = World(5, 0.9, 0.27);
  PoseGeometry g = SessionOf(world, 96, 0.04, &rng);
  auto across = [](const PoseGeometry& s, int camera) {
    const auto c = CameraPoseCovarianceGivenOthers(s);
    return c ? SpreadOf((*c)[camera], Eigen::Vector3d::UnitZ(), 0.9).across_rad : -1.0;
  };
  const double base = across(g, 2);
  ASSERT_GT(base, 0.0);
  PoseGeometry noisier = g;
  for (PinholeSensor& c : noisier.cameras) c.sigma_px *= 2.0;
  EXPECT_NEAR(across(noisier, 2), 2.0 * base, 1e-6 * base);
  PoseGeometry quarter = g;
  quarter.frame_sets.resize(24);
  EXPECT_NEAR(across(quarter, 2) / base, 2.0, 0.4);
  PoseGeometry blind = g;
  for (auto& f : blind.frame_sets)
    f.seen.erase(std::remove_if(f.seen.begin(), f.seen.end(),
                                [](const PoseGeometry::Sighting& s) { return s.camera == 4; }),
                 f.seen.end());
  EXPECT_FALSE(CameraPoseCovarianceGivenOthers(blind).has_value());
  EXPECT_FALSE(CameraPoseCovariance(blind).has_value());
  std::printf("camera 2 across its line of sight: %.4f deg on 96 sets, %.4f on 24\n", base / kDeg,
              across(quarter, 2) / kDeg);
}

TEST(FrameAlignment, APanAboutThePointACameraLooksAtIsFound) {
  std::mt19937_64 rng(16);
  std::normal_distribution<double> n(0.0, 1.0);
  const NamedPoses world = World(5, 0.9, 0.27);
  const int kSets = 24;  // the recorded service session's size (cli.install)
  // Each calibration's error: a draw from the covariance its corners imply (independent corners
  // of kNoisePx, 2-D RMS), the depths biased within +-0.21 %.
  const PoseGeometry session = SessionOf(world, kSets, kNoisePx / std::sqrt(2.0), &rng);
  const auto spread = CameraPoseCovariance(session);
  ASSERT_TRUE(spread.has_value());
  // The tolerances as `recalibrate --install` sets them: each camera's spread with the others held
  // (what an alignment on them leaves), the noise per coordinate twice (a detection counts once,
  // not four times), 3 sqrt(2) of its turns' and its sight point's spread, never below one
  // corner's angle (and that times Z).
  PoseGeometry judged = session;
  for (PinholeSensor& c : judged.cameras) c.sigma_px = 2.0 * kNoisePx / std::sqrt(2.0);
  const double k = 3.0 * std::sqrt(2.0), a = k * kNoisePx / kFocalPx;
  FrameAlignmentOptions o;
  double loosest = 0.0;
  const auto given = CameraPoseCovarianceGivenOthers(judged);
  ASSERT_TRUE(given.has_value());
  for (size_t i = 0; i < world.size(); ++i) {
    const double z = world[i].second.translation.norm();
    const PoseSpread t = SpreadOf((*given)[i], Eigen::Vector3d::UnitZ(), z);
    FrameTolerance lever;
    lever.translation_m = a * z;
    lever.along_axis_m = a * z + kSizeBias * z;
    lever.sight_m = z;
    const FrameTolerance tol = ToleranceFromSpread(lever, t, k, a);
    o.per_item[world[i].first] = tol;
    loosest = std::max(loosest, tol.tilt_rad);
  }
  // Drawn jointly (the cameras' errors are correlated through the object and the map).
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(*spread);
  const Eigen::MatrixXd root =
      eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  // The installed calibration's depths unbiased, the new one's within +-0.21 % (as above).
  auto calibration = [&](const NamedPoses& truth, bool biased = true) {
    NamedPoses out =
        Biased(truth, biased ? Uniform(5, 0.0021, &rng) : std::vector<double>(5, 0.0), &rng);
    Eigen::VectorXd z(root.cols());
    for (int j = 0; j < z.size(); ++j) z(j) = n(rng);
    const Eigen::VectorXd d = root * z;
    for (size_t i = 0; i < out.size(); ++i)
      out[i].second =
          out[i].second * Rigid3d::FromAngleAxis(d.segment<3>(6 * i), d.segment<3>(6 * i + 3));
    return out;
  };
  const int kSeeds = 200;
  const std::vector<double> pans = {0.1, 0.15, 0.2, 0.25, 0.3, 1.0};
  std::vector<int> found(pans.size(), 0);
  int false_alarms = 0, refused = 0, beside = 0;  // beside: unmoved, called moved beside a pan
  for (int seed = 0; seed < kSeeds; ++seed) {
    const int reference = seed % 5, panned = (seed / 5) % 5;
    const NamedPoses prev = InFrameOf(calibration(world, false), 0);
    const FrameAlignment kept = AlignFrames(prev, InFrameOf(calibration(world), reference), o);
    refused += kept.consensus == Consensus::kUnique ? 0 : 1;
    for (const AlignedItem& i : kept.items) {
      false_alarms += i.within ? 0 : 1;
      EXPECT_TRUE(i.within) << i.id << " seed " << seed << ": " << i.aligned_lateral_m * 1e3
                            << " mm aside, " << i.aligned_tilt_rad / kDeg << " deg across";
    }
    for (size_t p = 0; p < pans.size(); ++p) {
      NamedPoses moved = world;
      moved[panned].second = AboutSight(moved[panned].second, {n(rng), n(rng), 0.0}, pans[p]);
      const FrameAlignment m = AlignFrames(prev, InFrameOf(calibration(moved), reference), o);
      bool right = m.consensus == Consensus::kUnique;
      for (int i = 0; i < 5; ++i) {
        right = right && m.items[i].within == (i != panned);
        beside += i != panned && !m.items[i].within ? 1 : 0;
      }
      found[p] += right ? 1 : 0;
    }
  }
  std::printf(
      "%d sets, tolerances across the line of sight up to %.3f deg; %d seeds: %d unmoved "
      "cameras called moved (%d beside a panned one), %d refused; panned about the point it "
      "looks at, found:",
      kSets, loosest / kDeg, kSeeds, false_alarms, beside, refused);
  for (size_t p = 0; p < pans.size(); ++p) std::printf(" %.2f deg %d,", pans[p], found[p]);
  std::printf("\n");
  EXPECT_EQ(false_alarms, 0);
  EXPECT_EQ(beside, 0);
  EXPECT_EQ(refused, 0);
  EXPECT_EQ(found[pans.size() - 2], kSeeds);  // 0.3 deg
  EXPECT_EQ(found.back(), kSeeds);            // 1 deg
  // The test can fail: at 0.1 deg the pan is within the noise.
  EXPECT_LT(found.front(), kSeeds);
}

}  // namespace
}  // namespace mct
