// A mirrored optimum that the RMS does not show (tests/data/mirrored/README.md): its detections
// contradict it one by one (core/mapping/basin_check.h), so the mapper re-initialises and the
// certificate fails it when re-initialisation is off; right solutions are not contradicted.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "core/evaluation/evaluation.h"
#include "core/mapping/basin_check.h"
#include "core/mapping/certificate.h"
#include "core/mapping/mapper.h"

namespace mct {
namespace {

const std::string kDir = std::string(MCT_SOURCE_DIR) + "/tests/data/mirrored/";

struct Mapped {
  MapperResult result;
  Certificate certificate;
  AccuracySummary accuracy;
};

Mapped MapAndJudge(const MapperOptions& o) {
  Mapped run;
  auto session = ReadDetections(kDir + "detections.jsonl");
  EXPECT_TRUE(session.ok()) << (session.ok() ? "" : session.error().message);
  if (!session.ok()) return run;
  auto r = RunMapper(*session, o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  if (!r.ok()) return run;
  run.result = std::move(r).value();
  CertificateOptions co;
  co.held_out = false;  // the recording is 2 s: too short for held-out blocks
  auto c = ComputeCertificate(*session, run.result, o, co);
  EXPECT_TRUE(c.ok());
  if (c.ok()) run.certificate = std::move(c).value();
  auto truth = ReadCalibration(kDir + "truth_calibration.yaml");
  auto truth_traj = ReadTrajectory(kDir + "truth_trajectory.csv");
  EXPECT_TRUE(truth.ok() && truth_traj.ok());
  auto acc = EvaluateAccuracy(run.result.calibration, run.result.trajectory, *truth, *truth_traj);
  EXPECT_TRUE(acc.ok());
  if (acc.ok()) run.accuracy = *acc;
  return run;
}

TEST(MappingBasins, MirroredOptimumIsReinitialised) {
  const Mapped run = MapAndJudge(MapperOptions{});
  EXPECT_EQ(run.result.summary.skipped.count(
                "attempt: re-initialised: its detections contradict it (another IPPE basin)"),
            1u);
  EXPECT_LT(run.accuracy.scale_error, 0.001);          // 0.043 % (the mirrored one: 58 %)
  EXPECT_LT(run.accuracy.camera_rotation_deg, 0.5);    // 0.10 deg (179 deg)
  EXPECT_LT(run.accuracy.camera_translation_mm, 3.0);  // 2.2 mm at 0.3 px corner noise
  EXPECT_GT(run.certificate.basin_for, 2 * run.certificate.basin_against);  // 189 / 61
  EXPECT_NE(run.certificate.verdict, Verdict::kFailed);
}

TEST(MappingBasins, MirroredOptimumFailsTheCertificateWithoutReinitialisation) {
  MapperOptions o;
  o.retry_contradicted_fraction = 1.0;  // not checked: the first solution is kept
  const Mapped run = MapAndJudge(o);
  ASSERT_GT(run.accuracy.scale_error, 0.3);  // the mirrored solution (58 %)
  const Certificate& c = run.certificate;
  EXPECT_GT(c.basin_against, 2 * c.basin_for);  // 234 / 53
  EXPECT_EQ(c.verdict, Verdict::kFailed);
  bool named = false;
  for (const std::string& r : c.reasons)
    named |= r.find("a mirrored solution") != std::string::npos;
  EXPECT_TRUE(named) << "reasons do not name the mirrored solution";
  bool warned = false;
  for (const std::string& w : run.result.summary.warnings)
    warned |= w.find("probably a mirrored optimum") != std::string::npos;
  EXPECT_FALSE(warned) << "the mapper was told not to check";
}

TEST(MappingBasins, OptionsCheck) {
  MapperOptions o;
  o.retry_contradicted_fraction = -0.1;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("retry_contradicted_fraction"), std::string::npos);
  CertificateOptions co;
  co.failed_contradicted_fraction = std::nan("");
  EXPECT_FALSE(co.Check(&why));
  EXPECT_NE(why.find("failed_contradicted_fraction"), std::string::npos);
}

}  // namespace
}  // namespace mct
