// Sampled medoid (eq. 14-15), eq. 16 edge weights and the spanning tree (eq. 17).
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <ceres/ceres.h>

#include "core/geometry/calibration.h"
#include "core/mapping/bundle.h"
#include "core/mapping/medoid.h"
#include "core/mapping/pose_graph.h"

namespace mct::mapping {
namespace {

Rigid3d RandomPose(std::mt19937_64& rng, double angle, double dist) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)),
                 dist * Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

TEST(MappingMedoid, PicksInlierWithFortyPercentOutliers) {
  std::mt19937_64 rng(3);
  const Rigid3d truth(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(0.3, -0.1, 0.5));
  for (int s : {10, 50, 2000}) {  // exact (s <= samples) and sampled
    std::vector<Rigid3d> hyps;
    std::vector<bool> inlier;
    for (int k = 0; k < s; ++k) {
      const bool out = k % 5 < 2;  // 40 %
      // Inliers: 0.2 deg / 0.5 mm noise; outliers: flipped-like, 20-170 deg, 5 cm.
      const Rigid3d noise =
          out ? RandomPose(rng, 0.35 + 2.6 * (k % 7) / 7.0, 0.05) : RandomPose(rng, 0.0035, 0.0005);
      hyps.push_back(noise * truth);
      inlier.push_back(!out);
    }
    const MedoidResult m = SampledMedoid(hyps, ProbePoints(1.0), 64, 11);
    ASSERT_GE(m.index, 0);
    EXPECT_EQ(m.count, s);
    EXPECT_TRUE(inlier[m.index]) << "s=" << s;
    EXPECT_LT(RotationAngleBetween(hyps[m.index], truth), 0.01);
    // distance_sum is d(C~) over all s hypotheses, recomputed here.
    double d = 0.0;
    for (const auto& h : hyps)
      for (const auto& v : ProbePoints(1.0)) d += (hyps[m.index] * v - h * v).norm();
    EXPECT_NEAR(m.distance_sum, d, 1e-9 * d);
    // Same seed -> same pick.
    EXPECT_EQ(SampledMedoid(hyps, ProbePoints(1.0), 64, 11).index, m.index);
  }
}

TEST(MappingMedoid, EdgeWeightIsEquation16) {
  // Average distance times max(1, tau_n / s), not the raw sum.
  EXPECT_DOUBLE_EQ(EdgeWeight(20.0, 4, 10.0), 20.0 / 4 * (10.0 / 4));
  EXPECT_DOUBLE_EQ(EdgeWeight(20.0, 10, 10.0), 2.0);
  EXPECT_DOUBLE_EQ(EdgeWeight(200.0, 100, 10.0), 2.0);
  // Many consistent observations beat few with the same average.
  EXPECT_LT(EdgeWeight(100.0, 50, 10.0), EdgeWeight(6.0, 3, 10.0));
  EXPECT_TRUE(std::isinf(EdgeWeight(1.0, 0, 10.0)));
}

TEST(MappingGraph, SpanningTreeOnHandMadeGraph) {
  // Nodes 0..4, node 5 isolated. Truth root_from_node; edges carry a_from_b = inv(T_a) T_b.
  std::mt19937_64 rng(5);
  std::vector<Rigid3d> truth(6);
  for (int i = 1; i < 6; ++i) truth[i] = RandomPose(rng, 0.5 * i, 0.3);
  auto edge = [&](int a, int b, double w, bool corrupt) {
    Rigid3d t = truth[a].Inverse() * truth[b];
    if (corrupt) t = RandomPose(rng, 1.0, 0.2) * t;  // bad edges must not be used
    return GraphEdge{a, b, w, t};
  };
  std::vector<GraphEdge> edges = {
      edge(0, 1, 1.0, false), edge(1, 2, 2.0, false), edge(0, 2, 5.0, true), edge(3, 2, 1.5, false),
      edge(0, 3, 4.0, true),  edge(4, 3, 0.5, false), edge(1, 4, 3.0, true)};
  const SpanningTree tree = MinimumSpanningTree(6, edges, 0);
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(tree.reached[i]) << i;
    EXPECT_LT((tree.root_from_node[i].translation - truth[i].translation).norm(), 1e-12) << i;
    EXPECT_LT(RotationAngleBetween(tree.root_from_node[i], truth[i]), 1e-9) << i;
  }
  EXPECT_FALSE(tree.reached[5]);
  EXPECT_EQ(tree.parent[1], 0);
  EXPECT_EQ(tree.parent[2], 1);
  EXPECT_EQ(tree.parent[3], 2);
  EXPECT_EQ(tree.parent[4], 3);
  // Edge order does not matter; a different root re-expresses the same tree.
  std::reverse(edges.begin(), edges.end());
  const SpanningTree again = MinimumSpanningTree(6, edges, 0);
  EXPECT_EQ(again.parent, tree.parent);
  const SpanningTree from3 = MinimumSpanningTree(6, edges, 3);
  const Rigid3d expect = truth[3].Inverse() * truth[1];
  EXPECT_LT((from3.root_from_node[1].translation - expect.translation).norm(), 1e-12);
}

// A 640x480 camera with radial-tangential distortion, for the cost function tests.
Camera DistortedCamera() {
  Camera cam;
  cam.id = "c";
  cam.width = 640;
  cam.height = 480;
  cam.params = {520, 522, 318, 242, -0.12, 0.03, 0.001, -0.0008, 0.002};
  return cam;
}

// A pose as the bundle's 7-double block [qx qy qz qw tx ty tz].
void ToBlock(const Rigid3d& pose, double* block) {
  const Eigen::Quaterniond q = pose.rotation;
  const double v[7] = {
      q.x(), q.y(), q.z(), q.w(), pose.translation.x(), pose.translation.y(), pose.translation.z()};
  std::copy(v, v + 7, block);
}

// camera_from_rig, rig_from_object, object_from_marker: a marker ~0.8 m in front of the camera,
// the object turned by up to frame_angle rad.
void RandomChain(int seed, double frame_angle, Rigid3d poses[3]) {
  std::mt19937_64 rng(seed);
  poses[0] = RandomPose(rng, 0.3, 0.05);
  poses[1] = RandomPose(rng, frame_angle, 0.02);
  poses[2] = RandomPose(rng, 0.5, 0.03);
  poses[1].translation += Eigen::Vector3d(0, 0, 0.8);
}

// *d: a marker of nominal `side` whose corners are those of a `true_side` marker seen through the
// chain (camera_from_rig, rig_from_object, object_from_marker); false if a corner is not imaged.
bool ProjectMarker(const Camera& cam, const Rigid3d poses[3], double side, double true_side,
                   Detection* d) {
  d->side = side;
  const auto corners = MarkerCorners(true_side);
  for (int l = 0; l < 4; ++l)
    if (!Project(cam, poses[0] * poses[1] * poses[2] * corners[l], &d->corners[l])) return false;
  return true;
}

// The analytic detection cost must match the autodiff one on the manifold tangent space (the
// ambient quaternion columns may differ along q, which the manifold never moves along).
TEST(MappingBundle, AnalyticJacobianMatchesAutodiff) {
  const Camera cam = DistortedCamera();
  Rigid3d poses[3];
  RandomChain(9, 0.4, poses);
  Detection d;
  ASSERT_TRUE(ProjectMarker(cam, poses, 0.04, 0.04, &d));
  for (int l = 0; l < 4; ++l) d.corners[l] += Eigen::Vector2d(0.3 * l, -0.2 * l);
  double blocks[3][7];
  for (int b = 0; b < 3; ++b) ToBlock(poses[b], blocks[b]);
  const double* params[3] = {blocks[0], blocks[1], blocks[2]};
  std::unique_ptr<ceres::CostFunction> analytic(MakeDetectionCost(d, cam, true));
  std::unique_ptr<ceres::CostFunction> autodiff(MakeDetectionCost(d, cam, false));
  double ra[8], rb[8], ja[3][56], jb[3][56];
  double* jpa[3] = {ja[0], ja[1], ja[2]};
  double* jpb[3] = {jb[0], jb[1], jb[2]};
  ASSERT_TRUE(analytic->Evaluate(params, ra, jpa));
  ASSERT_TRUE(autodiff->Evaluate(params, rb, jpb));
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(ra[i], rb[i], 1e-9);
  ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>> manifold;
  for (int b = 0; b < 3; ++b) {
    Eigen::Matrix<double, 7, 6, Eigen::RowMajor> P;
    manifold.PlusJacobian(blocks[b], P.data());
    const Eigen::Map<Eigen::Matrix<double, 8, 7, Eigen::RowMajor>> A(ja[b]), B(jb[b]);
    const Eigen::Matrix<double, 8, 6> la = A * P, lb = B * P;
    EXPECT_LT((la - lb).norm(), 1e-6 * lb.norm()) << "block " << b << "\n" << la << "\n\n" << lb;
  }
}

// A steep view's size eliminated (variable projection): corners of a marker 2 % larger than its
// nominal side fit with zero residual, the residual never exceeds the fixed-size one, and the
// Jacobian is the derivative of that residual (Kaufman's form is exact at a zero residual).
TEST(MappingBundle, FreeSizeCostEliminatesTheSize) {
  const Camera cam = DistortedCamera();
  Rigid3d poses[3];
  RandomChain(11, 0.9, poses);
  Detection d;
  ASSERT_TRUE(ProjectMarker(cam, poses, 0.04, 1.02 * 0.04, &d));
  double blocks[3][7];
  for (int b = 0; b < 3; ++b) ToBlock(poses[b], blocks[b]);
  const double* params[3] = {blocks[0], blocks[1], blocks[2]};
  std::unique_ptr<ceres::CostFunction> fixed(MakeDetectionCost(d, cam, true));
  std::unique_ptr<ceres::CostFunction> free(MakeDetectionCost(d, cam, true, true));
  double rf[8], rs[8], js[3][56];
  double* jps[3] = {js[0], js[1], js[2]};
  ASSERT_TRUE(fixed->Evaluate(params, rf, nullptr));
  ASSERT_TRUE(free->Evaluate(params, rs, jps));
  const Eigen::Map<const Eigen::Matrix<double, 8, 1>> res_fixed(rf), res_free(rs);
  EXPECT_GT(res_fixed.norm(), 0.1);
  EXPECT_LT(res_free.norm(), 1e-6);
  // Central differences of the eliminated residual along each tangent direction.
  ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>> manifold;
  for (int b = 0; b < 3; ++b) {
    Eigen::Matrix<double, 7, 6, Eigen::RowMajor> P;
    manifold.PlusJacobian(blocks[b], P.data());
    const Eigen::Map<Eigen::Matrix<double, 8, 7, Eigen::RowMajor>> A(js[b]);
    const Eigen::Matrix<double, 8, 6> analytic = A * P;
    Eigen::Matrix<double, 8, 6> numeric;
    for (int i = 0; i < 6; ++i) {
      double delta[6] = {0, 0, 0, 0, 0, 0}, plus[7], minus[7], rp[8], rm[8];
      const double eps = 1e-6;
      delta[i] = eps;
      manifold.Plus(blocks[b], delta, plus);
      delta[i] = -eps;
      manifold.Plus(blocks[b], delta, minus);
      const double* pp[3] = {params[0], params[1], params[2]};
      pp[b] = plus;
      ASSERT_TRUE(free->Evaluate(pp, rp, nullptr));
      pp[b] = minus;
      ASSERT_TRUE(free->Evaluate(pp, rm, nullptr));
      for (int r = 0; r < 8; ++r) numeric(r, i) = (rp[r] - rm[r]) / (2 * eps);
    }
    EXPECT_LT((analytic - numeric).norm(), 1e-4 * numeric.norm()) << "block " << b << "\n"
                                                                  << analytic << "\n\n"
                                                                  << numeric;
  }
  // With noise the eliminated residual is the best over sizes: no scanned size does better.
  for (int l = 0; l < 4; ++l) d.corners[l] += Eigen::Vector2d(0.3 * l, -0.2 * (l % 2));
  std::unique_ptr<ceres::CostFunction> noisy(MakeDetectionCost(d, cam, true, true));
  ASSERT_TRUE(noisy->Evaluate(params, rs, nullptr));
  const double best = res_free.squaredNorm();
  for (double s = 0.95; s <= 1.05; s += 0.001) {
    Detection scaled = d;
    scaled.side = s * d.side;
    std::unique_ptr<ceres::CostFunction> at(MakeDetectionCost(scaled, cam, true));
    ASSERT_TRUE(at->Evaluate(params, rf, nullptr));
    EXPECT_GE(res_fixed.squaredNorm(), best - 1e-9) << "size " << s;
  }
}

}  // namespace
}  // namespace mct::mapping
