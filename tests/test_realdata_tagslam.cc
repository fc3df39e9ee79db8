// Real recording tagslam-rig4-fisheye (4 fisheye cameras on a moving rig, a static 35-tag board):
// recalibrate with MC-Mapper and compare with TagSLAM's solution (reference/) on the same
// detections, with the same reprojection code: per-camera medians no worse than the reference's,
// a flat board, camera baselines close to the reference's. Numbers are printed for
// docs/realdata.md.
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "core/evaluation/evaluation.h"
#include "core/evaluation/transfer.h"
#include "core/mapping/mapper.h"

namespace mct {
namespace {

const std::string kDir = std::string(MCT_SHARED_DATA) + "/tagslam-rig4-fisheye";

double Baseline(const Calibration& c, int i, int j) {
  return (c.cameras[i].rig_from_camera.translation - c.cameras[j].rig_from_camera.translation)
      .norm();
}

TEST(RealdataTagslam, RecalibrationMatchesOrBeatsTagslam) {
  auto session = ReadDetections(kDir + "/detections.jsonl");
  ASSERT_TRUE(session.ok()) << session.error().message;
  auto ref = ReadCalibration(kDir + "/reference/calibration.yaml");
  ASSERT_TRUE(ref.ok()) << ref.error().message;
  auto ref_traj = ReadTrajectory(kDir + "/reference/trajectory.csv");
  ASSERT_TRUE(ref_traj.ok()) << ref_traj.error().message;

  MapperOptions mo;
  mo.num_threads = 2;
  auto ours = RunMapper(*session, mo);
  ASSERT_TRUE(ours.ok()) << ours.error().message;
  const MapperSummary& ms = ours->summary;
  std::printf("mapper: %d/%d frames posed, rms %.3f px, %.1f s init + %.1f s BA (%d iterations)\n",
              ms.frames_posed, ms.frames_total, ms.final_rms_px, ms.init_seconds, ms.solve_seconds,
              ms.iterations);
  ASSERT_EQ(ours->calibration.cameras.size(), 4u);
  ASSERT_EQ(ours->calibration.objects.size(), 1u);
  EXPECT_EQ(ours->calibration.objects[0].markers.size(), 35u);
  EXPECT_GE(ms.frames_posed, 1470);  // the reference poses 1478 (all non-empty frames)

  auto our_rep = ReprojectTrajectory(ours->calibration, ours->trajectory, *session);
  ASSERT_TRUE(our_rep.ok()) << our_rep.error().message;
  auto ref_rep = ReprojectTrajectory(*ref, *ref_traj, *session);
  ASSERT_TRUE(ref_rep.ok()) << ref_rep.error().message;
  EXPECT_EQ(ref_rep->frames, 1478);
  for (const auto& cam : ref->cameras) {
    const PixelErrorStats& o = our_rep->per_camera.at(cam.camera.id);
    const PixelErrorStats& r = ref_rep->per_camera.at(cam.camera.id);
    std::printf(
        "%s: ours median %.3f mean %.3f p90 %.3f (%d corners) | reference median %.3f "
        "mean %.3f p90 %.3f (%d corners)\n",
        cam.camera.id.c_str(), o.median_px, o.mean_px, o.p90_px, o.count, r.median_px, r.mean_px,
        r.p90_px, r.count);
    EXPECT_LE(o.median_px, r.median_px) << cam.camera.id;
    EXPECT_GE(o.count, 0.97 * r.count) << cam.camera.id;  // not better by dropping corners
  }
  // The README's reference numbers, as a check of our reprojection code itself.
  EXPECT_NEAR(ref_rep->per_camera.at("cam0").median_px, 1.75, 0.01);
  EXPECT_NEAR(ref_rep->per_camera.at("cam2").median_px, 1.99, 0.01);

  const double flat_ours = MaxCentreDistanceFromPlane(ours->calibration.objects[0]);
  const double flat_ref = MaxCentreDistanceFromPlane(ref->objects[0]);
  std::printf("board flatness (max centre distance from plane): ours %.2f mm, reference %.2f mm\n",
              flat_ours * 1e3, flat_ref * 1e3);
  EXPECT_LE(flat_ours, 0.005);
  EXPECT_NEAR(flat_ref, 0.0023, 0.0001);

  // Rig agreement: camera baselines and relative orientations (independent of the rig frame). The
  // Horn alignment of EvaluateAccuracy fits 4 centres 0.1-0.2 m apart, so a few mm of centre error
  // tilt it by ~1 deg; its camera rotation and rig pose errors are printed, not asserted.
  const Calibration& oc = ours->calibration;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) {
      const int oi = oc.CameraIndex(ref->cameras[i].camera.id);
      const int oj = oc.CameraIndex(ref->cameras[j].camera.id);
      const double b_ours = Baseline(oc, oi, oj), b_ref = Baseline(*ref, i, j);
      std::printf("baseline %s-%s: ours %.1f mm, reference %.1f mm, diff %+.1f mm\n",
                  ref->cameras[i].camera.id.c_str(), ref->cameras[j].camera.id.c_str(),
                  b_ours * 1e3, b_ref * 1e3, (b_ours - b_ref) * 1e3);
      EXPECT_NEAR(b_ours, b_ref, 0.005);
      // Relative orientation cam_i_from_cam_j, also independent of the rig frame.
      const double rot_deg =
          RotationAngleBetween(
              oc.cameras[oi].rig_from_camera.Inverse() * oc.cameras[oj].rig_from_camera,
              ref->cameras[i].rig_from_camera.Inverse() * ref->cameras[j].rig_from_camera) *
          180.0 / M_PI;
      std::printf("relative rotation %s-%s: ours vs reference %.3f deg\n",
                  ref->cameras[i].camera.id.c_str(), ref->cameras[j].camera.id.c_str(), rot_deg);
      // No ground truth: the two solutions weigh the asynchronous frames differently (Huber vs
      // TagSLAM's plain least squares); measured 0.41-0.74 deg, bound loosely.
      EXPECT_LT(rot_deg, 1.0);
    }
  auto acc = EvaluateAccuracy(oc, ours->trajectory, *ref, *ref_traj);
  ASSERT_TRUE(acc.ok()) << acc.error().message;
  std::printf(
      "vs reference after alignment: cameras %.2f mm / %.3f deg, layout %.2f mm, scale "
      "%.4f, rig pose median %.2f mm / %.3f deg\n",
      acc->camera_translation_mm, acc->camera_rotation_deg, acc->configuration_mm, acc->scale_error,
      acc->object_translation_median_mm, acc->object_rotation_median_deg);
  EXPECT_LT(acc->configuration_mm, 2.0);  // layout aligned on its own marker corners
  EXPECT_LT(acc->scale_error, 0.005);
}

}  // namespace
}  // namespace mct
