// Solver internals of the tracker: the chord (stored-Jacobian) passes against full evaluations,
// the inlined radtan projection against core/geometry's, fisheye fallback, covariance checks.
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "core/tracking/pose_solver.h"
#include "core/tracking/tracker.h"
#include "tests/support/tracking_synth.h"

namespace mct {
namespace {

using synth::PerCamera;

constexpr int64_t kFrameNs = 16'666'667;  // 60 Hz

// Sqrt of e^T cov^-1 e: a pose difference in standard deviations.
double Mahalanobis(const Rigid3d& a, const Rigid3d& b, const Matrix6d& covariance) {
  const Vector6d e = PerturbationBetween(a, b);
  return std::sqrt(e.dot(covariance.ldlt().solve(e)));
}

// Default options (chord trial passes) against the exact Gauss-Newton minimum (a Jacobian pass at
// every trial point, tolerance 1e-6 sigma): the poses must agree to a small fraction of their
// standard deviation on every frame of a 60 Hz trajectory (the default tolerance alone allows
// 0.01 sigma).
void CompareChordWithFullJacobian(bool top_grid, double* max_sigma, double* chord_fraction) {
  synth::TrackingSynthOptions o;
  o.top_grid = top_grid;
  o.height = top_grid ? 0.6 : 0.3;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  TrackerOptions full_options;
  full_options.max_jacobian_change = 0.0;
  full_options.step_tolerance_sigma = 1e-6;
  full_options.max_iterations = 50;
  ObjectTracker chord(rig.calibration, 0, {}), full(rig.calibration, 0, full_options);
  std::mt19937_64 rng(7);
  *max_sigma = 0.0;
  int chord_passes = 0, solves = 0;
  for (int f = 0; f < 150; ++f) {
    const PerCamera dets =
        synth::Render(rig, {synth::TruthPose(rig, 0, f * kFrameNs * 1e-9)}, 0.3, &rng);
    const TrackSummary a = chord.Track(dets, f * kFrameNs);
    const TrackSummary b = full.Track(dets, f * kFrameNs);
    ASSERT_TRUE(a.has_pose && b.has_pose) << f;
    EXPECT_EQ(b.chord_passes, 0);
    EXPECT_EQ(a.detections, b.detections);
    *max_sigma =
        std::max(*max_sigma, Mahalanobis(b.rig_from_object, a.rig_from_object, b.covariance));
    EXPECT_NEAR(a.rms_px, b.rms_px, 1e-3 * b.rms_px) << f;
    // Same linearisation quality: covariance traces within 1%.
    EXPECT_NEAR(a.covariance.trace(), b.covariance.trace(), 1e-2 * b.covariance.trace()) << f;
    if (f > 0) {
      chord_passes += a.chord_passes > 0;
      ++solves;
    }
  }
  *chord_fraction = static_cast<double>(chord_passes) / solves;
}

TEST(TrackingSolver, ChordPassesGiveTheFullJacobianPose) {
  for (bool top_grid : {false, true}) {
    double max_sigma = 0.0, chord_fraction = 0.0;
    CompareChordWithFullJacobian(top_grid, &max_sigma, &chord_fraction);
    EXPECT_LT(max_sigma, 0.02) << "top_grid " << top_grid;
    EXPECT_GT(chord_fraction, 0.8) << "top_grid " << top_grid;  // the fast path is taken
    RecordProperty(top_grid ? "max_sigma_grid" : "max_sigma_faces", std::to_string(max_sigma));
    std::printf("top_grid %d: max difference %.4f sigma, chord used in %.0f%% of the solves\n",
                top_grid, max_sigma, 100.0 * chord_fraction);
  }
}

struct Problem {
  std::vector<TrackerCamera> cameras;
  std::vector<PoseCorner> corners;
  int detections = 0;
  Rigid3d truth;
};

Problem MakeProblem(const synth::TrackingRig& rig, double t, double noise, uint64_t seed) {
  Problem p;
  for (const auto& c : rig.calibration.cameras) {
    const Rigid3d cfr = c.rig_from_camera.Inverse();
    p.cameras.push_back({c.camera, cfr.rotation.toRotationMatrix(), cfr.translation});
  }
  p.truth = synth::TruthPose(rig, 0, t);
  std::mt19937_64 rng(seed);
  const PerCamera dets = synth::Render(rig, {p.truth}, noise, &rng);
  const auto local = MarkerCorners(rig.options.marker_size);
  for (size_t c = 0; c < dets.size(); ++c)
    for (const auto& obs : dets[c]) {
      for (int l = 0; l < 4; ++l)
        p.corners.push_back({rig.calibration.objects[0].Find(obs.id)->object_from_marker * local[l],
                             obs.corners[l], static_cast<int>(c), p.detections});
      ++p.detections;
    }
  return p;
}

// The inlined radtan projection and the fisheye fallback against CornerResidual (which uses
// core/geometry's ProjectWithJacobian), plus the per-detection squared errors.
TEST(TrackingSolver, FullPassMatchesCornerResidualsForBothModels) {
  for (CameraModel model : {CameraModel::kPinholeRadTan, CameraModel::kFisheyeEquidistant}) {
    synth::TrackingRig rig = synth::MakeTrackingRig({});
    Problem p = MakeProblem(rig, 0.6, 0.5, 3);
    if (model == CameraModel::kFisheyeEquidistant)
      for (TrackerCamera& c : p.cameras) {
        c.camera.model = model;
        c.camera.params[4] = 0.05, c.camera.params[5] = -0.01, c.camera.params[6] = 0.002;
        c.camera.params[7] = 0.0, c.camera.params[8] = 0.0;
      }
    Vector6d off;
    off << 0.004, -0.003, 0.002, 0.001, 0.002, -0.001;
    const Rigid3d pose = ApplyPerturbation(p.truth, off);
    TrackerOptions options;
    std::vector<double> sq(p.detections, 0.0), D(6 * p.corners.size());
    PoseEvaluation eval;
    EvaluatePose(p.cameras, p.corners, {}, pose, options, true, &eval, {sq.data(), D.data()});
    Matrix6d H = Matrix6d::Zero();
    Vector6d g = Vector6d::Zero();
    std::vector<double> sq_ref(p.detections, 0.0);
    double cost = 0.0, min_depth = 1e9;
    for (const PoseCorner& c : p.corners) {
      Eigen::Vector2d r;
      Eigen::Matrix<double, 2, 6> J;
      ASSERT_TRUE(CornerResidual(p.cameras[c.camera], pose.rotation.toRotationMatrix(),
                                 pose.translation, c, &r, &J));
      const LossValue l = EvaluateLoss(options.loss, options.loss_px, r.squaredNorm());
      H += l.weight * J.transpose() * J;
      g += l.weight * J.transpose() * r;
      cost += l.rho;
      sq_ref[c.detection] += r.squaredNorm();
      const TrackerCamera& tc = p.cameras[c.camera];
      min_depth = std::min(min_depth,
                           (tc.camera_from_rig_R * (pose * c.p_object) + tc.camera_from_rig_t).z());
    }
    EXPECT_LT((eval.H - H).norm(), 1e-9 * H.norm());
    EXPECT_LT((eval.g - g).norm(), 1e-9 * g.norm());
    EXPECT_NEAR(eval.cost, cost, 1e-9 * cost);
    EXPECT_NEAR(eval.min_depth, min_depth, 1e-12);
    for (int d = 0; d < p.detections; ++d) EXPECT_NEAR(sq[d], sq_ref[d], 1e-9 * sq_ref[d]);
    // A chord pass at the linearisation point itself gives the exact gradient; nearby it stays
    // within the relative Jacobian change.
    PoseEvaluation chord;
    EvaluatePoseChord(p.cameras, p.corners, {}, pose, options, &chord,
                      {nullptr, nullptr, D.data()});
    EXPECT_LT((chord.g - eval.g).norm(), 1e-12 * eval.g.norm());
    EXPECT_NEAR(chord.cost, eval.cost, 1e-12 * eval.cost);
    Vector6d step;
    step << 1e-3, -1e-3, 5e-4, 1e-4, -2e-4, 1e-4;
    const Rigid3d near = ApplyPerturbation(pose, step);
    PoseEvaluation exact_near, chord_near;
    EvaluatePose(p.cameras, p.corners, {}, near, options, true, &exact_near);
    EvaluatePoseChord(p.cameras, p.corners, {}, near, options, &chord_near,
                      {nullptr, nullptr, D.data()});
    EXPECT_NEAR(chord_near.cost, exact_near.cost, 1e-12 * exact_near.cost);
    const double change =
        (step.head<3>().norm() * eval.max_lever + step.tail<3>().norm()) / eval.min_depth;
    const Vector6d dg = chord_near.g - exact_near.g;
    // In the metric of H: the gradient error moves the solution by |H^-1/2 dg|.
    const Eigen::LLT<Matrix6d> llt(eval.H);
    EXPECT_LT(llt.matrixL().solve(dg).norm(),
              3.0 * change * llt.matrixL().solve(exact_near.g - eval.g).norm() + 1e-9);
  }
}

// PoseCovariance (LLT) against the eigen-decomposition inverse; rank-deficient H is refused.
TEST(TrackingSolver, CovarianceMatchesEigenInverseAndRejectsRankDeficiency) {
  const synth::TrackingRig rig = synth::MakeTrackingRig({});
  const Problem p = MakeProblem(rig, 1.1, 0.3, 5);
  PoseEvaluation eval;
  EvaluatePose(p.cameras, p.corners, {}, p.truth, {}, true, &eval);
  const int n = static_cast<int>(p.corners.size());
  const std::optional<Matrix6d> cov = PoseCovariance(eval.H, eval.cost, n);
  ASSERT_TRUE(cov);
  const Eigen::SelfAdjointEigenSolver<Matrix6d> es(eval.H);
  const Matrix6d ref = eval.cost / (2.0 * n - 6.0) * es.eigenvectors() *
                       es.eigenvalues().cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
  EXPECT_LT((*cov - ref).norm(), 1e-8 * ref.norm());
  // One marker seen head-on constrains everything, but a point-like H (rank 2) does not.
  Eigen::Matrix<double, 2, 6> J = Eigen::Matrix<double, 2, 6>::Random();
  EXPECT_FALSE(PoseCovariance(J.transpose() * J, 1.0, 8));
  // Nearly rank deficient: one direction 1e-12 of the others.
  Matrix6d H = eval.H;
  const Vector6d v = es.eigenvectors().col(0);
  H -= (v.dot(H * v) * (1.0 - 1e-13)) * v * v.transpose();
  EXPECT_FALSE(PoseCovariance(H, eval.cost, n));
  EXPECT_FALSE(PoseCovariance(eval.H, eval.cost, 3));
}

// The warm path: one Jacobian pass and chord passes for the rest, on the benchmark's rig.
TEST(TrackingSolver, WarmSolveUsesOneJacobianPass) {
  synth::TrackingSynthOptions o;
  o.top_grid = true;
  o.height = 0.6;
  const synth::TrackingRig rig = synth::MakeTrackingRig(o);
  ObjectTracker tracker(rig.calibration, 0, {});
  std::mt19937_64 rng(12);
  int jacobian = 0, chord = 0, steps = 0, frames = 0;
  for (int f = 0; f < 60; ++f) {
    const TrackSummary s = tracker.Track(
        synth::Render(rig, {synth::TruthPose(rig, 0, f * kFrameNs * 1e-9)}, 0.3, &rng),
        f * kFrameNs);
    ASSERT_TRUE(s.has_pose);
    EXPECT_GE(s.detections, 35);
    if (f < 3) continue;  // cold start and the first predictions without velocity
    jacobian += s.jacobian_passes;
    chord += s.chord_passes;
    steps += s.iterations;
    ++frames;
  }
  EXPECT_EQ(jacobian, frames);
  EXPECT_LE(steps, 2 * frames);
  EXPECT_EQ(chord, steps);
  std::printf("per warm solve: %.2f LM steps, %.2f Jacobian passes, %.2f chord passes\n",
              1.0 * steps / frames, 1.0 * jacobian / frames, 1.0 * chord / frames);
}

}  // namespace
}  // namespace mct
