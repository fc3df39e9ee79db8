// Markers never seen in one image with a linked marker (the object's faces each seen alone):
// the rig links cameras that see the same face at the same time, and each face is placed on the
// object through the rig (mapping::PlaceMarkersThroughRig, InitMapAndRig).
#include <cmath>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "core/evaluation/evaluation.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/initializer.h"
#include "core/mapping/mapper.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

// Each image keeps its smallest-id marker only: no marker-pair edge at all.
DetectionSession OneMarkerPerImage(DetectionSession session) {
  for (auto& fs : session.frames)
    for (auto& obs : fs.cameras) {
      if (obs.size() < 2) continue;
      const auto first = std::min_element(
          obs.begin(), obs.end(),
          [](const MarkerObservation& a, const MarkerObservation& b) { return a.id < b.id; });
      obs = {*first};
    }
  return session;
}

// With the true rig and exact corners, every loose marker seen by a camera while another sees
// the reference component lands exactly where it is on the object (relative to the reference
// marker): the chain object_from_C = (rig_from_ci ci_from_object)^-1 rig_from_cj cj_from_C, with
// the IPPE solution the candidates agree on. (At 0.2 px noise the medoid of these single-marker
// candidates is an initialisation: 2-7 mm and 1.7-3 deg off here, one marker with few candidates
// 32 mm; the bundle adjustment takes it from there, as `Mapping.MarkersNeverInOneImage...`.)
TEST(MappingFaces, LooseMarkersArePlacedThroughTheTrueRig) {
  synth::MappingSynthOptions so;
  so.noise_px = 0.0;
  const auto s = synth::MakeMappingSynth(so);
  const DetectionSession session = OneMarkerPerImage(s.session);
  std::map<std::string, int> skipped;
  auto hyps = mapping::BuildHypotheses(session, MapperOptions{}.tau_e, &skipped);
  ASSERT_TRUE(hyps.ok()) << hyps.error().message;
  const MapperOptions options;
  auto markers = mapping::InitMarkerMap(*hyps, options);
  ASSERT_TRUE(markers.ok()) << markers.error().message;
  ASSERT_EQ(markers->object_from_marker.size(), 1u);  // the reference marker alone
  const size_t loose = mapping::UnconnectedMarkers(*markers).size();
  ASSERT_GE(loose, 3u);
  ASSERT_EQ(markers->loose_components.size(), loose);  // one component per marker
  mapping::RigInit rig;
  for (const auto& c : s.truth.cameras) {
    rig.mapped.push_back(true);
    rig.rig_from_camera.push_back(c.rig_from_camera);
  }
  const int placed = mapping::PlaceMarkersThroughRig(*hyps, rig, options, &*markers);
  EXPECT_EQ(placed, static_cast<int>(loose));
  EXPECT_TRUE(markers->loose_components.empty());
  const RigidObject& truth = s.truth.objects.at(0);
  const Rigid3d ref_from_object =
      truth.Find(markers->reference_marker)->object_from_marker.Inverse();
  for (const auto& [id, ref_from_marker] : markers->object_from_marker) {
    const Rigid3d want = ref_from_object * truth.Find(id)->object_from_marker;
    const double mm = 1e3 * (ref_from_marker.translation - want.translation).norm();
    const double deg = ref_from_marker.rotation.angularDistance(want.rotation) * 180.0 / M_PI;
    std::printf("marker %d: %.3f mm %.3f deg\n", id, mm, deg);
    EXPECT_LT(mm, 0.01) << id;
    EXPECT_LT(deg, 0.01) << id;
  }
}

const std::string kDir = std::string(MCT_SOURCE_DIR) + "/tests/data/faces_apart/";

// tests/data/faces_apart: no image shows two faces, and the cameras see the same face at the same
// time in 7 frame sets only. The mapper failed on it (cams 1-4 "never connected" to cam0).
TEST(MappingFaces, ARecordingWhoseImagesEachShowOneFaceIsCalibrated) {
  auto session = ReadDetections(kDir + "detections.jsonl");
  ASSERT_TRUE(session.ok()) << session.error().message;
  auto r = RunMapper(*session, MapperOptions{});
  ASSERT_TRUE(r.ok()) << r.error().message;
  for (const auto& c : r->summary.cameras) EXPECT_TRUE(c.mapped) << c.id << ": " << c.why_not;
  auto truth = ReadCalibration(kDir + "truth_calibration.yaml");
  auto truth_traj = ReadTrajectory(kDir + "truth_trajectory.csv");
  ASSERT_TRUE(truth.ok() && truth_traj.ok());
  auto acc = EvaluateAccuracy(r->calibration, r->trajectory, *truth, *truth_traj);
  ASSERT_TRUE(acc.ok()) << acc.error().message;
  std::printf("faces apart: %d/%d frame sets posed, scale %.3f %%, cameras %.2f mm %.3f deg\n",
              r->summary.frames_posed, r->summary.frames_total, 100 * acc->scale_error,
              acc->camera_translation_mm, acc->camera_rotation_deg);
  EXPECT_GE(r->summary.frames_posed, r->summary.frames_total * 95 / 100);
  // The right solution, at the accuracy these corners allow: blur 1.3 px puts them +0.08 px
  // inward (2 b / side = 1.07 % of scale; docs/benchmarks.md), measured 0.75 % / 10.2 mm. A wrong
  // basin or a face placed mirrored is tens of mm and degrees off.
  EXPECT_LT(acc->scale_error, 0.015);
  EXPECT_LT(acc->camera_translation_mm, 20.0);
  EXPECT_LT(acc->camera_rotation_deg, 0.5);
}

}  // namespace
}  // namespace mct
