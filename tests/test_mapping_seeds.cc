// RunMapper over many seeds on the hard cases of the IPPE ambiguity (2 cm markers, 6-12 px, most
// detections ambiguous; 3 cameras): every seed must recover, not only a lucky one.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/mapping/mapper.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

using synth::CompareWithTruth;
using synth::MakeMappingSynth;
using synth::MappingSynthOptions;

constexpr int kSeeds = 8;

// Returns the number of seeds that recovered: no frame rotated > 1 deg, cameras < 3 mm, BA RMS
// within 25 % of the corner noise (RMS of the 2-D corner error = sqrt(2) * sigma),  >= 95 % of
// the frames posed (a frame seen by one camera through a single ambiguous marker may be dropped).
void CountRecovered(MappingSynthOptions o, const char* name, int* recovered) {
  int& ok = *recovered;
  ok = 0;
  bool checked_retry = false;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    o.seed = static_cast<uint64_t>(seed) * 7919u;
    const auto s = MakeMappingSynth(o);
    auto r = RunMapper(s.session, {});
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
    if (!r.ok()) continue;
    const auto e = CompareWithTruth(s, *r);
    const double rms_bound = 1.25 * std::sqrt(2.0) * o.noise_px;
    const bool good = e.pose_max_deg < 1.0 && e.camera_max_m < 3e-3 &&
                      r->summary.final_rms_px < rms_bound &&
                      e.frames_compared >= 0.95 * static_cast<double>(s.session.frames.size());
    EXPECT_TRUE(good) << name << " seed " << seed << ": max rot " << e.pose_max_deg << " deg, cams "
                      << e.camera_max_m * 1e3 << " mm, rms " << r->summary.final_rms_px
                      << " px, frames " << e.frames_compared;
    ok += good;
    // The retry path must be as reproducible as the first attempt: rerun one seed that used it.
    if (!checked_retry &&
        r->summary.skipped.count("attempt: re-initialised after a high final RMS")) {
      checked_retry = true;
      auto again = RunMapper(s.session, {});
      ASSERT_TRUE(again.ok());
      EXPECT_EQ(again->summary.final_rms_px, r->summary.final_rms_px);
      ASSERT_EQ(again->trajectory.size(), r->trajectory.size());
      for (size_t i = 0; i < r->trajectory.size(); ++i)
        EXPECT_EQ(again->trajectory[i].rig_from_object.translation,
                  r->trajectory[i].rig_from_object.translation);
    }
    std::printf(
        "%s seed %d: %s rot max %.2f deg, cams %.2f mm, markers %.3f mm, rms %.3f -> %.3f px\n",
        name, seed, good ? "ok  " : "FAIL", e.pose_max_deg, e.camera_max_m * 1e3,
        e.marker_max_m * 1e3, r->summary.initial_rms_px, r->summary.final_rms_px);
  }
  std::printf("%s: %d/%d seeds recovered\n", name, ok, kSeeds);
}

TEST(MappingSeeds, SmallMarkersFiveCamerasNoise02) {
  MappingSynthOptions o;
  o.marker_size = 0.02;
  o.num_frames = 150;
  o.noise_px = 0.2;
  int ok = 0;
  CountRecovered(o, "2cm 5cam 0.2px", &ok);
  EXPECT_EQ(ok, kSeeds);
}

TEST(MappingSeeds, SmallMarkersFiveCamerasNoise03) {
  MappingSynthOptions o;
  o.marker_size = 0.02;
  o.num_frames = 150;
  o.noise_px = 0.3;
  int ok = 0;
  CountRecovered(o, "2cm 5cam 0.3px", &ok);
  EXPECT_EQ(ok, kSeeds);
}

TEST(MappingSeeds, SmallMarkersThreeCameras) {
  MappingSynthOptions o;
  o.marker_size = 0.02;
  o.num_cameras = 3;
  o.num_frames = 200;
  o.noise_px = 0.2;
  int ok = 0;
  CountRecovered(o, "2cm 3cam 0.2px", &ok);
  EXPECT_EQ(ok, kSeeds);
}

}  // namespace
}  // namespace mct
