// `mctrack report --html`'s computations: corner residuals, co-visibility, what moved between two
// calibrations (also when the reference camera moved), and the page's embedding of the data.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "support/mapping_synth.h"
#include "tools/report_compare.h"
#include "tools/report_data.h"
#include "tools/report_residuals.h"

namespace mct::tools {
namespace {

constexpr double kDeg = M_PI / 180.0;

synth::MappingSynth ExactSynth() {
  synth::MappingSynthOptions o;
  o.num_cameras = 4;
  o.num_frames = 30;
  o.noise_px = 0.0;
  return synth::MakeMappingSynth(o);
}

std::vector<TrajectoryRow> TruthTrajectory(const synth::MappingSynth& s) {
  std::vector<TrajectoryRow> rows;
  for (size_t f = 0; f < s.session.frames.size(); ++f) {
    TrajectoryRow r;
    r.frame = s.session.frames[f].frame;
    r.object = s.truth.objects.at(0).id;
    r.rig_from_object = s.rig_from_object[f];
    rows.push_back(r);
  }
  return rows;
}

TEST(ReportResiduals, ExactDetectionsGiveZeroAndAShiftedCornerShows) {
  synth::MappingSynth s = ExactSynth();
  const auto rows = TruthTrajectory(s);
  auto r = ComputeResiduals(s.truth, rows, s.session);
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->cameras.size(), 4u);
  EXPECT_EQ(r->rows_matched, 30);
  EXPECT_EQ(r->detections, s.detections);
  EXPECT_EQ(r->detections_used, s.detections);
  for (const auto& c : r->cameras) {
    EXPECT_GT(c.stats.count, 0) << c.id;
    EXPECT_LT(c.stats.max_px, 1e-6) << c.id;
  }
  // Shift one corner of one detection of cam2 by (3, -4) px: a 5 px residual in its cell.
  int frame = -1;
  for (auto& fs : s.session.frames) {
    if (fs.cameras[2].empty()) continue;
    fs.cameras[2][0].corners[1] += Eigen::Vector2d(3.0, -4.0);
    frame = static_cast<int>(fs.frame);
    break;
  }
  ASSERT_GE(frame, 0);
  auto shifted = ComputeResiduals(s.truth, rows, s.session);
  ASSERT_TRUE(shifted.ok());
  const CameraResiduals& c2 = shifted->cameras[2];
  EXPECT_NEAR(c2.stats.max_px, 5.0, 1e-6);
  EXPECT_LT(shifted->cameras[1].stats.max_px, 1e-6);
  int cells_with_vector = 0;
  for (size_t k = 0; k < c2.map_mean.size(); ++k) {
    if (c2.map_mean[k].norm() < 1e-6) continue;
    ++cells_with_vector;
    EXPECT_NEAR(c2.map_mean[k].x() / c2.map_mean[k].y(), -0.75, 1e-6);
    EXPECT_NEAR(c2.map_mean[k].norm() * c2.map_count[k], 5.0, 1e-6);
  }
  EXPECT_EQ(cells_with_vector, 1);
  int counted = c2.overflow;
  for (int n : c2.histogram) counted += n;
  EXPECT_EQ(counted, c2.stats.count);
}

TEST(ReportResiduals, CovisibilityCountsSharedMarkersPerFrameSet) {
  synth::MappingSynth s = ExactSynth();
  auto r = ComputeResiduals(s.truth, TruthTrajectory(s), s.session);
  ASSERT_TRUE(r.ok());
  long expected01 = 0, diag0 = 0;
  for (const auto& fs : s.session.frames) {
    diag0 += static_cast<long>(fs.cameras[0].size());
    for (const auto& a : fs.cameras[0])
      for (const auto& b : fs.cameras[1]) expected01 += a.id == b.id;
  }
  EXPECT_EQ(r->covisibility[0][0], diag0);
  EXPECT_EQ(r->covisibility[0][1], expected01);
  EXPECT_EQ(r->covisibility[1][0], expected01);
}

TEST(ReportResiduals, WrongSessionIsAnError) {
  synth::MappingSynth s = ExactSynth();
  auto rows = TruthTrajectory(s);
  for (auto& row : rows) row.frame += 1000;
  auto r = ComputeResiduals(s.truth, rows, s.session);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("none of the trajectory"), std::string::npos);
  for (auto& c : s.session.cameras) c.id = "other_" + c.id;
  auto r2 = ComputeResiduals(s.truth, TruthTrajectory(s), s.session);
  ASSERT_FALSE(r2.ok());
  EXPECT_NE(r2.error().message.find("no camera id in common"), std::string::npos);
}

// Moves camera `moved` by 10 mm and 1 deg, then re-expresses the rig in camera `new_reference`'s
// frame (as a recalibration with that reference camera would write it).
Calibration Moved(const Calibration& cal, int moved, int new_reference) {
  Calibration out = cal;
  const Rigid3d bump(
      Eigen::Quaterniond(Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d(0, 1, 1).normalized())),
      Eigen::Vector3d(0.006, -0.008, 0.0));
  out.cameras[moved].rig_from_camera = out.cameras[moved].rig_from_camera * bump;  // in its frame
  const Rigid3d new_from_old = out.cameras[new_reference].rig_from_camera.Inverse();
  for (auto& c : out.cameras) c.rig_from_camera = new_from_old * c.rig_from_camera;
  out.reference_camera = out.cameras[new_reference].camera.id;
  return out;
}

TEST(ReportCompare, FindsTheMovedCameraEvenWhenItIsTheReference) {
  const Calibration before = ExactSynth().truth;
  for (int moved : {0, 2}) {
    const Calibration after = Moved(before, moved, 0);
    const CalibrationComparison c = CompareCalibrations(before, after);
    ASSERT_EQ(c.cameras.items.size(), 4u);
    for (int i = 0; i < 4; ++i) {
      const FrameChange& f = c.cameras.items[i];
      if (i == moved) {
        EXPECT_NEAR(f.aligned_translation_m, 0.010, 1e-9) << "moved " << moved;
        EXPECT_NEAR(f.aligned_rotation_rad / kDeg, 1.0, 1e-6) << "moved " << moved;
        EXPECT_FALSE(f.in_alignment);
      } else {
        EXPECT_LT(f.aligned_translation_m, 1e-9) << "camera " << i << ", moved " << moved;
        EXPECT_LT(f.aligned_rotation_rad, 1e-9);
      }
    }
    // As written, a moved reference camera makes every other camera seem to move.
    if (moved == 0) {
      EXPECT_GT(c.cameras.items[1].written_translation_m, 0.005);
    }
  }
}

TEST(ReportCompare, ChangedReferenceFrameIsNoMove) {
  const Calibration before = ExactSynth().truth;
  Calibration after = before;
  const Rigid3d new_from_old = after.cameras[3].rig_from_camera.Inverse();
  for (auto& c : after.cameras) c.rig_from_camera = new_from_old * c.rig_from_camera;
  after.cameras[1].camera.params[0] += 2.5;
  const CalibrationComparison c = CompareCalibrations(before, after);
  for (const auto& f : c.cameras.items) {
    EXPECT_LT(f.aligned_translation_m, 1e-9) << f.id;
    EXPECT_LT(f.aligned_rotation_rad, 1e-9) << f.id;
  }
  ASSERT_EQ(c.intrinsics.size(), 4u);
  EXPECT_DOUBLE_EQ(c.intrinsics[1].fx, 2.5);
  EXPECT_DOUBLE_EQ(c.intrinsics[0].fx, 0.0);
  ASSERT_EQ(c.objects.size(), 1u);
  for (const auto& f : c.objects[0].second.items) EXPECT_LT(f.aligned_translation_m, 1e-12);
}

TEST(ReportPage, DataIsEmbeddedSafely) {
  synth::MappingSynth s = ExactSynth();
  HtmlReportInputs in;
  in.calibration_dir = "</script><script>alert(1)</script> @MCT_JS@";
  in.calibration = s.truth;
  in.trajectory = TruthTrajectory(s);
  in.summary = {{"format", "mctrack-recalibration-summary"}};
  const std::string page = ReportHtml(ReportData(in, HtmlReportOptions{}));
  EXPECT_EQ(page.find("alert(1)</script>"), std::string::npos);
  EXPECT_NE(page.find("\\u003c/script>\\u003cscript>alert(1)"), std::string::npos);
  EXPECT_EQ(page.find("@MCT_"), page.find("@MCT_JS@\",\"calibration\""));  // only the id's
  EXPECT_NE(page.find("function drawView3d"), std::string::npos);
  EXPECT_EQ(page.find("http://"), std::string::npos);  // nothing fetched
  EXPECT_EQ(page.find("https://"), std::string::npos);
}

}  // namespace
}  // namespace mct::tools
