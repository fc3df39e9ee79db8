// RunMapper end to end on synthetic rigs (tests/support/mapping_synth.h).
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/markers/ippe.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

using synth::CompareWithTruth;
using synth::MakeMappingSynth;
using synth::MappingSynth;
using synth::MappingSynthOptions;

MapperResult RunOk(const DetectionSession& session, const MapperOptions& options = {}) {
  auto r = RunMapper(session, options);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  if (!r.ok()) return {};
  return std::move(r).value();
}

// Bounds: cameras < 1 mm, marker corners < 0.2 mm, object poses < 0.3 mm / 0.15 deg mean.
void ExpectAccurate(const MappingSynth& s, const MapperResult& r, double pose_mean_m = 0.3e-3,
                    double pose_mean_deg = 0.15, double pose_max_deg = 1.0) {
  const auto e = CompareWithTruth(s, r);
  const auto& sum = r.summary;
  EXPECT_EQ(r.calibration.cameras.size(), s.truth.cameras.size());
  EXPECT_EQ(r.calibration.objects.at(0).markers.size(), 8u);
  EXPECT_LT(e.camera_max_m, 1e-3);
  EXPECT_LT(e.marker_max_m, 0.2e-3);
  EXPECT_LT(e.pose_mean_m, pose_mean_m);
  EXPECT_LT(e.pose_mean_deg, pose_mean_deg);
  EXPECT_LT(e.pose_max_deg, pose_max_deg);
  EXPECT_LT(sum.final_rms_px, 0.4);
  EXPECT_TRUE(sum.warnings.empty()) << sum.warnings.front();
  printf(
      "cams %.3f mm, markers %.3f mm, poses %.3f mm %.3f deg (max %.3f), frames %d/%d, rms %.3f -> "
      "%.3f px, %d it, init %.3f s, solve %.3f s\n",
      e.camera_max_m * 1e3, e.marker_max_m * 1e3, e.pose_mean_m * 1e3, e.pose_mean_deg,
      e.pose_max_deg, sum.frames_posed, sum.frames_total, sum.initial_rms_px, sum.final_rms_px,
      sum.iterations, sum.init_seconds, sum.solve_seconds);
}

TEST(Mapping, FiveCameras) {
  const auto s = MakeMappingSynth({});
  const MapperResult r = RunOk(s.session);
  ExpectAccurate(s, r);
}

TEST(Mapping, ThreeCameras) {
  MappingSynthOptions o;
  o.num_cameras = 3;
  o.num_frames = 200;
  const auto s = MakeMappingSynth(o);
  // Per-frame pose accuracy is noise-limited: with 3 cameras 120 deg apart many frames are seen
  // by one camera only, whose depth from 4 cm markers at 0.9 m is ~3x worse (measured 0.42 mm,
  // 0.165 deg mean over 6 seeds 0.21-0.53 mm); cameras and markers keep the 5-camera bounds.
  ExpectAccurate(s, RunOk(s.session), 0.6e-3, 0.25);
}

TEST(Mapping, FisheyeRig) {
  MappingSynthOptions o;
  o.model = CameraModel::kFisheyeEquidistant;
  o.focal = 420.0;
  const auto s = MakeMappingSynth(o);
  ExpectAccurate(s, RunOk(s.session));
}

TEST(Mapping, SmallAmbiguousMarkersNoFlippedFrames) {
  MappingSynthOptions o;
  o.marker_size = 0.02;
  o.num_frames = 200;
  const auto s = MakeMappingSynth(o);
  // The data must really be ambiguous for this test to mean something.
  int ambiguous = 0, total = 0;
  for (const auto& fs : s.session.frames)
    for (size_t c = 0; c < fs.cameras.size(); ++c)
      for (const auto& obs : fs.cameras[c]) {
        const auto h = SolveMarkerPose(s.session.cameras[c], obs.corners, o.marker_size);
        ++total;
        ambiguous += h && h->ambiguity_ratio < 2.0;
      }
  EXPECT_GT(ambiguous, total / 4) << ambiguous << " of " << total;
  const MapperResult r = RunOk(s.session);
  const auto e = CompareWithTruth(s, r);
  EXPECT_LT(e.pose_max_deg, 1.0);  // no flipped frame
  EXPECT_LT(e.camera_max_m, 2e-3);
  EXPECT_LT(e.marker_max_m, 0.3e-3);
  printf(
      "small markers: %d/%d ambiguous; cams %.3f mm markers %.3f mm poses %.3f mm %.3f deg max "
      "%.3f\n",
      ambiguous, total, e.camera_max_m * 1e3, e.marker_max_m * 1e3, e.pose_mean_m * 1e3,
      e.pose_mean_deg, e.pose_max_deg);
}

TEST(Mapping, DisconnectedCameraIsAnErrorNamingIt) {
  auto s = MakeMappingSynth({});
  // cam3's detections move to frames of their own: it sees markers, never with another camera.
  DetectionSession session = s.session;
  std::vector<FrameSet> extra;
  for (auto& fs : session.frames) {
    FrameSet only = fs;
    for (size_t c = 0; c < only.cameras.size(); ++c)
      if (c != 3) only.cameras[c].clear();
    only.frame += 100000;
    fs.cameras[3].clear();
    extra.push_back(only);
  }
  session.frames.insert(session.frames.end(), extra.begin(), extra.end());
  auto r = RunMapper(session, {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("camera cam3 never saw a marker"), std::string::npos)
      << r.error().message;
  EXPECT_EQ(r.error().message.find("cam1 never"), std::string::npos) << r.error().message;

  // A camera without any detection.
  DetectionSession blind = s.session;
  for (auto& fs : blind.frames) fs.cameras[2].clear();
  auto b = RunMapper(blind, {});
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().message.find("camera cam2 has no usable marker detection"), std::string::npos)
      << b.error().message;
  // Opt-in: left out and reported, the others still calibrated.
  MapperOptions allow;
  allow.allow_unmapped_cameras = true;
  auto a = RunMapper(blind, allow);
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->calibration.cameras.size(), 4u);
  EXPECT_FALSE(a->summary.cameras[2].mapped);
  EXPECT_FALSE(a->summary.cameras[2].why_not.empty());

  // The reference camera without detections.
  DetectionSession no_ref = s.session;
  for (auto& fs : no_ref.frames) fs.cameras[0].clear();
  auto n = RunMapper(no_ref, {});
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.error().message.find("reference camera cam0"), std::string::npos);
}

TEST(Mapping, RareMarkerIsNotMappedAndReported) {
  auto s = MakeMappingSynth({});
  // A false detection: id 33 (not on the object) twice in cam1 with arbitrary corners.
  for (int f : {10, 40}) {
    MarkerObservation o;
    o.id = 33;
    o.corners = {Eigen::Vector2d(100, 100), Eigen::Vector2d(112, 101), Eigen::Vector2d(111, 113),
                 Eigen::Vector2d(99, 112)};
    s.session.frames[f].cameras[1].push_back(o);
  }
  const MapperResult r = RunOk(s.session);
  const auto& markers = r.summary.markers;
  ASSERT_EQ(markers.size(), 9u);
  EXPECT_EQ(markers.back().id, 33);
  EXPECT_FALSE(markers.back().mapped);
  EXPECT_EQ(markers.back().observations, 2);
  EXPECT_NE(markers.back().why_not.find("min_marker_observations"), std::string::npos);
  EXPECT_EQ(r.calibration.objects.at(0).Find(33), nullptr);
  const auto e = CompareWithTruth(s, r);
  EXPECT_LT(e.marker_max_m, 0.2e-3);
  EXPECT_LT(e.camera_max_m, 1e-3);
  // With the threshold lowered to 2 it is kept (and mapped somewhere).
  MapperOptions keep;
  keep.min_marker_observations = 2;
  const MapperResult k = RunOk(s.session, keep);
  EXPECT_EQ(k.summary.markers.size(), 9u);
  EXPECT_TRUE(k.summary.markers.back().mapped || !k.summary.markers.back().why_not.empty());
  EXPECT_EQ(k.summary.markers.back().why_not.find("min_marker_observations"), std::string::npos);
  // A garbage detection must not stop the bundle adjustment of the rest.
  EXPECT_LT(k.summary.final_rms_px, 0.4);
  const auto ek = CompareWithTruth(s, k);
  EXPECT_LT(ek.camera_max_m, 1e-3);
}

TEST(Mapping, MarkerWithoutPairEdgeIsPlacedThroughTheCameras) {
  auto s = MakeMappingSynth({});
  // Every image showing marker 7 shows nothing else: no marker-pair edge reaches it. (Even frames
  // keep only marker 7, odd frames lose it, so that marker 6 beside it keeps its own edges.)
  int alone = 0;
  for (auto& fs : s.session.frames)
    for (auto& cam : fs.cameras) {
      std::vector<MarkerObservation> kept;
      for (const auto& o : cam)
        if ((o.id == 7) == (fs.frame % 2 == 0)) kept.push_back(o);
      const bool has7 = std::any_of(cam.begin(), cam.end(), [](auto& o) { return o.id == 7; });
      if (!has7) continue;
      alone += fs.frame % 2 == 0;
      cam = kept;
    }
  ASSERT_GT(alone, 20);
  const MapperResult r = RunOk(s.session);
  ASSERT_EQ(r.summary.markers.size(), 8u);
  EXPECT_TRUE(r.summary.markers[7].mapped) << r.summary.markers[7].why_not;
  ASSERT_NE(r.calibration.objects.at(0).Find(7), nullptr);
  const auto e = CompareWithTruth(s, r);
  EXPECT_LT(e.marker_max_m, 0.2e-3);
  EXPECT_LT(e.camera_max_m, 1e-3);
  EXPECT_LT(e.pose_max_deg, 1.0);
  EXPECT_LT(r.summary.final_rms_px, 0.4);
  EXPECT_TRUE(r.summary.warnings.empty()) << r.summary.warnings.front();
}

bool SameBits(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation.coeffs() == b.rotation.coeffs() && a.translation == b.translation;
}

TEST(Mapping, DeterministicBitForBit) {
  MappingSynthOptions o;
  o.num_frames = 80;
  const auto s = MakeMappingSynth(o);
  const MapperResult a = RunOk(s.session), b = RunOk(s.session);
  ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
  for (size_t i = 0; i < a.trajectory.size(); ++i) {
    EXPECT_TRUE(SameBits(a.trajectory[i].rig_from_object, b.trajectory[i].rig_from_object)) << i;
    EXPECT_EQ(a.trajectory[i].rms_px, b.trajectory[i].rms_px);
  }
  ASSERT_EQ(a.calibration.cameras.size(), b.calibration.cameras.size());
  for (size_t i = 0; i < a.calibration.cameras.size(); ++i)
    EXPECT_TRUE(SameBits(a.calibration.cameras[i].rig_from_camera,
                         b.calibration.cameras[i].rig_from_camera));
  for (size_t i = 0; i < a.calibration.objects[0].markers.size(); ++i)
    EXPECT_TRUE(SameBits(a.calibration.objects[0].markers[i].object_from_marker,
                         b.calibration.objects[0].markers[i].object_from_marker));
  EXPECT_EQ(a.summary.final_rms_px, b.summary.final_rms_px);
}

void ExpectSameBits(const MapperResult& a, const MapperResult& b) {
  ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
  for (size_t i = 0; i < a.trajectory.size(); ++i)
    EXPECT_TRUE(SameBits(a.trajectory[i].rig_from_object, b.trajectory[i].rig_from_object)) << i;
  ASSERT_EQ(a.calibration.cameras.size(), b.calibration.cameras.size());
  for (size_t i = 0; i < a.calibration.cameras.size(); ++i)
    EXPECT_TRUE(SameBits(a.calibration.cameras[i].rig_from_camera,
                         b.calibration.cameras[i].rig_from_camera));
  ASSERT_EQ(a.calibration.objects[0].markers.size(), b.calibration.objects[0].markers.size());
  for (size_t i = 0; i < a.calibration.objects[0].markers.size(); ++i)
    EXPECT_TRUE(SameBits(a.calibration.objects[0].markers[i].object_from_marker,
                         b.calibration.objects[0].markers[i].object_from_marker));
  EXPECT_EQ(a.summary.final_rms_px, b.summary.final_rms_px);
  EXPECT_EQ(a.summary.skipped, b.summary.skipped);
  EXPECT_EQ(a.summary.warnings, b.summary.warnings);
}

// Hypotheses built before the mapper (recalibrate's several-objects check builds them) are
// mapped as the mapper's own would be: the same result bit for bit and the same skipped counts;
// built with another tau_e they are not used.
TEST(Mapping, PrebuiltHypothesesGiveTheSameResult) {
  MappingSynthOptions o;
  o.num_frames = 80;
  auto s = MakeMappingSynth(o);
  // An unusable detection (marker 2 twice in one image) and a rare false one (id 33), so that
  // the skipped counts and the rare-marker drop are compared too.
  auto& image5 = s.session.frames[5].cameras[0];
  auto& image9 = s.session.frames[9].cameras[1];
  ASSERT_FALSE(image5.empty() || image9.empty());
  image5.push_back(image5.front());
  image9.push_back({33, image9.front().corners});
  const MapperResult plain = RunOk(s.session);
  EXPECT_EQ(plain.summary.skipped.count("detection: marker id seen twice in one image"), 1u);
  auto built = mapping::BuildHypotheses(s.session, MapperOptions{}.tau_e);
  ASSERT_TRUE(built.ok());
  const size_t built_detections = built->set.detections.size();
  mapping::HypothesisSet used;
  auto r = RunMapper(s.session, {}, &used, &*built);
  ASSERT_TRUE(r.ok()) << r.error().message;
  ExpectSameBits(plain, *r);
  EXPECT_EQ(used.detections.size(), built_detections - 1);  // id 33 dropped
  // Built with another tau_e: ignored, the mapper builds its own.
  MapperOptions strict;
  strict.tau_e = 1.5;
  auto other = mapping::BuildHypotheses(s.session, 3.0);
  ASSERT_TRUE(other.ok());
  auto rs = RunMapper(s.session, strict, nullptr, &*other);
  ASSERT_TRUE(rs.ok());
  ExpectSameBits(RunOk(s.session, strict), *rs);
}

TEST(Mapping, RefineIntrinsicsRecoversFocalLength) {
  MappingSynthOptions o;
  o.num_frames = 120;
  const auto s = MakeMappingSynth(o);
  DetectionSession perturbed = s.session;
  perturbed.cameras[2].params[0] *= 1.03;
  perturbed.cameras[2].params[1] *= 1.03;
  MapperOptions opt;
  const MapperResult fixed = RunOk(perturbed, opt);
  opt.refine_intrinsics = true;
  const MapperResult refined = RunOk(perturbed, opt);
  const double truth = s.session.cameras[2].params[0];
  const double fx = refined.calibration.cameras[2].camera.params[0];
  EXPECT_NEAR(fx, truth, 0.004 * truth);  // 3 % off -> within 0.4 %
  EXPECT_LT(refined.summary.final_rms_px, 0.4);
  EXPECT_GT(fixed.summary.final_rms_px, refined.summary.final_rms_px);
  // Unrefined cameras keep their input intrinsics exactly.
  EXPECT_EQ(fixed.calibration.cameras[2].camera.params, perturbed.cameras[2].params);
  printf("fx %.2f (truth %.2f, start %.2f), rms fixed %.3f refined %.3f\n", fx, truth,
         perturbed.cameras[2].params[0], fixed.summary.final_rms_px, refined.summary.final_rms_px);
}

TEST(Mapping, ReportsAndTrajectoryRows) {
  const auto s = MakeMappingSynth({});
  std::vector<std::string> stages;
  MapperOptions opt;
  opt.object_id = "wand";
  opt.progress = [&](const std::string& stage, double) { stages.push_back(stage); };
  const MapperResult r = RunOk(s.session, opt);
  EXPECT_GE(stages.size(), 5u);
  ASSERT_EQ(r.summary.cameras.size(), 5u);
  int obs = 0;
  for (const auto& c : r.summary.cameras) {
    EXPECT_TRUE(c.mapped);
    EXPECT_GT(c.observations, 0);
    EXPECT_GT(c.rms_px, 0.1);
    EXPECT_LT(c.rms_px, 0.5);
    obs += c.observations;
  }
  EXPECT_EQ(obs, s.detections);
  ASSERT_EQ(r.summary.markers.size(), 8u);
  const RigidObject& object = r.calibration.objects.at(0);
  EXPECT_EQ(object.id, "wand");
  EXPECT_EQ(object.reference_marker, 0);
  for (size_t i = 0; i < object.markers.size(); ++i) {
    EXPECT_EQ(object.markers[i].id, static_cast<int>(i));
    EXPECT_DOUBLE_EQ(object.markers[i].size, 0.04);
  }
  EXPECT_EQ(r.calibration.reference_camera, "cam0");
  EXPECT_EQ(r.trajectory.size(), s.session.frames.size());
  for (const auto& row : r.trajectory) {
    EXPECT_EQ(row.object, "wand");
    EXPECT_EQ(row.t_ns, s.session.frames[row.frame].t_ns);
    EXPECT_GE(row.cameras, 1);
    EXPECT_GE(row.markers, 1);
    EXPECT_LT(row.rms_px, 1.0);
  }
}

// The detector's corners make a marker seen steeply (>= 50 deg) too large, by up to a few tenths
// of a percent (docs/benchmarks.md, "What carries the per-camera size bias"): a size error the
// residuals cannot show, which moves each camera along its line of sight by the share of steep
// views it had. Emulated here on exact synthetic corners: +0.6 % x (angle - 50) / 20 deg, 0 below
// 50 deg. max_view_angle_deg (default 50) frees those views' size in the final solve.
TEST(Mapping, SteepViewsSizeLeftFree) {
  MappingSynthOptions so;
  so.noise_px = 0.05;
  so.min_facing_cos = std::cos(72.0 * M_PI / 180.0);
  MappingSynth s = MakeMappingSynth(so);
  const RigidObject& object = s.truth.objects.at(0);
  int steep = 0;
  for (size_t f = 0; f < s.session.frames.size(); ++f)
    for (size_t c = 0; c < s.session.cameras.size(); ++c)
      for (MarkerObservation& o : s.session.frames[f].cameras[c]) {
        const Rigid3d camera_from_marker = s.truth.cameras[c].rig_from_camera.Inverse() *
                                           s.rig_from_object[f] *
                                           object.Find(o.id)->object_from_marker;
        const Eigen::Vector3d n = camera_from_marker.rotation * Eigen::Vector3d::UnitZ();
        const double angle =
            std::acos(std::abs(n.dot(camera_from_marker.translation.normalized()))) * 180 / M_PI;
        const double grow = 0.006 * std::clamp((angle - 50.0) / 20.0, 0.0, 1.0);
        steep += angle > 50.0;
        Eigen::Vector2d centre = Eigen::Vector2d::Zero();
        for (const auto& p : o.corners) centre += 0.25 * p;
        for (auto& p : o.corners) p = centre + (1.0 + grow) * (p - centre);
      }
  ASSERT_GT(steep, 300);
  MapperOptions all;
  all.max_view_angle_deg = 0.0;
  const MapperResult a = RunOk(s.session, all);
  MapperOptions cut;
  cut.max_view_angle_deg = 50.0;
  const MapperResult b = RunOk(s.session, cut);
  const auto ea = CompareWithTruth(s, a), eb = CompareWithTruth(s, b);
  printf("all views: cams %.3f mm, markers %.3f mm; <= 50 deg: cams %.3f mm, markers %.3f mm\n",
         ea.camera_max_m * 1e3, ea.marker_max_m * 1e3, eb.camera_max_m * 1e3,
         eb.marker_max_m * 1e3);
  EXPECT_GT(ea.camera_max_m, 0.6e-3);  // the emulated bias matters (0.78 mm measured)
  EXPECT_LT(eb.camera_max_m, 0.4 * ea.camera_max_m);
  EXPECT_LT(eb.camera_max_m, 0.5e-3);
  EXPECT_LT(eb.marker_max_m, 0.2e-3);
  const int left_out = b.summary.size_free_detections;
  EXPECT_GT(left_out, steep / 2);
  EXPECT_LE(left_out, steep + steep / 20);  // angles from the solution, not the truth
  EXPECT_EQ(a.summary.size_free_detections, 0);
  EXPECT_EQ(b.summary.frames_posed, a.summary.frames_posed);
  // The RMS still judges them (at their true size).
  EXPECT_GT(b.summary.final_rms_px, 0.0);
  MapperOptions bad;
  bad.max_view_angle_deg = 90.0;
  EXPECT_FALSE(bad.Check(nullptr));
}

}  // namespace
}  // namespace mct
