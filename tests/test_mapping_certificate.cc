// The recalibration certificate (core/mapping/certificate.h) on small synthetic rigs: a good
// recording is ok; recordings made poor on purpose are suspect or failed for the right reason.
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "core/mapping/certificate.h"
#include "core/mapping/certificate_internal.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/mapping/measured_scale.h"
#include "tests/support/certificate_match.h"
#include "tests/support/mapping_synth.h"

namespace mct {
namespace {

using synth::MakeMappingSynth;
using synth::MappingSynthOptions;

struct Certified {
  MapperResult result;
  Certificate cert;
};

Certified Certify(const DetectionSession& session, const MapperOptions& mo = {},
                  const CertificateOptions& co = {}) {
  Certified run;
  mapping::HypothesisSet hypotheses;  // as mctrack recalibrate does
  auto r = RunMapper(session, mo, &hypotheses);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  if (!r.ok()) return run;
  run.result = std::move(r).value();
  auto c = ComputeCertificate(session, run.result, mo, co, &hypotheses);
  EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error().message);
  if (c.ok()) run.cert = std::move(c).value();
  const Certificate& k = run.cert;
  std::printf(
      "verdict %s: noise %.3f px (%d), rms %.3f (%.2fx), posed %d/%d, flipped %d, held out "
      "%d blocks %d frames rms %.3f\n",
      VerdictName(k.verdict), k.noise_px, k.noise_detections, k.final_rms_px, k.rms_over_noise,
      k.frames_posed, k.frames_with_detections, k.frames_flipped, k.held_out_blocks,
      k.held_out_frames, k.held_out_rms_px);
  for (const auto& e : k.cameras)
    std::printf("  camera %s: noise %.3f fit %.3f held fit %.3f held %.3f (%d) ratio %.2f\n",
                e.id.c_str(), e.noise_px, e.fit_rms_px, e.held_out_fit_rms_px, e.held_out_rms_px,
                e.held_out_observations, e.held_out_ratio);
  for (const auto& e : k.markers)
    std::printf("  marker %s: fit %.3f held %.3f (%d) ratio %.2f co-visible %d\n", e.id.c_str(),
                e.fit_rms_px, e.held_out_rms_px, e.held_out_observations, e.held_out_ratio,
                e.co_visible_images);
  for (const auto& why : k.reasons) std::printf("  %s\n", why.c_str());
  return run;
}

bool HasReason(const Certificate& c, const std::string& words) {
  for (const auto& r : c.reasons)
    if (r.find(words) != std::string::npos) return true;
  return false;
}

TEST(MappingCertificate, GoodRecordingIsOk) {
  MappingSynthOptions o;
  o.num_frames = 120;
  const auto s = MakeMappingSynth(o);
  const Certified run = Certify(s.session);
  const Certificate& c = run.cert;
  EXPECT_EQ(c.verdict, Verdict::kOk);
  EXPECT_TRUE(c.reasons.empty());
  // 0.2 px per axis = 0.283 px 2-D RMS; the median estimate from ~2000 detections is within 10 %.
  EXPECT_NEAR(c.noise_px, o.noise_px * std::sqrt(2.0), 0.1 * o.noise_px * std::sqrt(2.0));
  EXPECT_TRUE(c.held_out_done) << c.held_out_note;
  EXPECT_GE(c.held_out_frames, 30);  // >= 1 s at 30 frame sets per second
  for (const auto& e : c.cameras) {
    EXPECT_GT(e.held_out_ratio, 0.8) << e.id;
    EXPECT_LT(e.held_out_ratio, 1.2) << e.id;
    // At the markers: the cameras stand 0.9 m from the object's path at 520 px focal length.
    EXPECT_NEAR(e.held_out_rms_m / e.held_out_rms_px, 0.9 / 520, 0.25 * 0.9 / 520) << e.id;
    EXPECT_NEAR(e.held_out_fit_rms_m / e.held_out_fit_rms_px, 0.9 / 520, 0.25 * 0.9 / 520);
  }
  // The mapper's hypotheses handed over give the certificate built from the session alone.
  auto alone = ComputeCertificate(s.session, run.result, {}, {});
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(alone->noise_px, c.noise_px);
  EXPECT_EQ(alone->noise_detections, c.noise_detections);
  EXPECT_EQ(alone->held_out_rms_px, c.held_out_rms_px);
  EXPECT_EQ(alone->verdict, c.verdict);
  ASSERT_EQ(alone->cameras.size(), c.cameras.size());
  for (size_t k = 0; k < c.cameras.size(); ++k)
    EXPECT_EQ(alone->cameras[k].fit_rms_px, c.cameras[k].fit_rms_px);
}

// The measurements beside the held-out check on a second thread (CertificateOptions::parallel,
// the default) give the certificate of the serial run bit for bit, every field; without the
// held-out check (then all on one thread) both say why not.
TEST(MappingCertificate, ParallelCertificateIsTheSerialOne) {
  MappingSynthOptions o;
  o.num_frames = 120;
  o.noise_px = 0.3;
  const auto s = MakeMappingSynth(o);
  const Certified run = Certify(s.session);
  for (bool held_out : {true, false}) {
    SCOPED_TRACE(held_out ? "held out" : "no held-out check");
    CertificateOptions serial, parallel;
    serial.parallel = false;
    serial.held_out = parallel.held_out = held_out;
    ASSERT_TRUE(parallel.parallel);
    auto a = ComputeCertificate(s.session, run.result, {}, serial);
    auto b = ComputeCertificate(s.session, run.result, {}, parallel);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->held_out_done, held_out);
    testing::ExpectSameCertificate(*a, *b);
  }
}

TEST(MappingCertificate, BadIntrinsicsAreSuspect) {
  MappingSynthOptions o;
  o.num_frames = 120;
  auto s = MakeMappingSynth(o);
  // Camera 2's intrinsics wrong, as from a poor intrinsic calibration. A focal length error
  // alone is absorbed by the camera's distance to the object (fx, fy 3 % off: 1.06x the noise),
  // a radial distortion error by the object's small extent in the image (k1 + 1: 1.46x).
  // fy 3 % off with fx right: an aspect error that no camera distance absorbs.
  s.session.cameras[2].params[1] *= 1.03;
  const Certificate c = Certify(s.session).cert;
  EXPECT_EQ(c.verdict, Verdict::kSuspect);
  EXPECT_TRUE(HasReason(c, "camera cam2 reprojects at")) << c.reasons.size();
  EXPECT_EQ(c.reasons.size(), 1u);  // the other cameras are not blamed
}

// Each camera image keeps one marker, except in every 30th frame set: marker pairs are seen
// together in a handful of images, as when the markers occlude each other or face away.
TEST(MappingCertificate, FewCoVisibleMarkersAreSuspect) {
  MappingSynthOptions o;
  o.num_frames = 120;
  auto s = MakeMappingSynth(o);
  for (size_t f = 0; f < s.session.frames.size(); ++f)
    for (auto& image : s.session.frames[f].cameras)
      if (f % 30 != 0 && image.size() > 1) image.resize(1);
  const Certified run = Certify(s.session);
  const Certificate& c = run.cert;
  EXPECT_NE(c.verdict, Verdict::kOk);
  EXPECT_TRUE(HasReason(c, "too few co-visible markers"));
  const auto e = synth::CompareWithTruth(s, run.result);
  std::printf("truth: cameras %.3f mm, markers %.3f mm, worst frame %.3f deg\n",
              e.camera_max_m * 1e3, e.marker_max_m * 1e3, e.pose_max_deg);
}

// Small markers (2 cm at 0.9 m) seen by 3 cameras only when they face them (cos > 0.6): many
// frame sets rest on one ambiguous marker and end on its mirrored pose until re-solved (17 of
// 120; the result's worst frame is 1.1 deg off, above the 1 deg target).
TEST(MappingCertificate, FlippedFramesAreSuspect) {
  MappingSynthOptions o;
  o.num_frames = 120;
  o.num_cameras = 3;
  o.marker_size = 0.02;
  o.min_facing_cos = 0.6;
  const auto s = MakeMappingSynth(o);
  const Certificate c = Certify(s.session).cert;
  EXPECT_EQ(c.verdict, Verdict::kSuspect);
  EXPECT_GT(c.frames_flipped, 6);  // > 5 % of 120
  EXPECT_TRUE(HasReason(c, "re-solved from the other IPPE solution"));
}

// A camera whose intrinsics are grossly wrong (fy 20 % off) fails, and so does the whole fit.
TEST(MappingCertificate, GrossIntrinsicsErrorFails) {
  MappingSynthOptions o;
  o.num_frames = 120;
  auto s = MakeMappingSynth(o);
  s.session.cameras[2].params[1] *= 1.2;
  const Certificate c = Certify(s.session).cert;
  EXPECT_EQ(c.verdict, Verdict::kFailed);
  EXPECT_TRUE(HasReason(c, "failed: camera cam2 reprojects at"));
  EXPECT_FALSE(c.record_next.empty());
}

// Corners far more precise than any intrinsics (0.01 px noise, the whole-marker fit's class) and
// a camera whose aspect is 0.5 % off: its 0.07 px are 4.6x its 0.015 px noise, which
// without the floor (CertificateOptions::min_noise_px) fails a calibration good to that level.
TEST(MappingCertificate, HundredthsOfAPixelOverPreciseCornersDoNotFail) {
  MappingSynthOptions o;
  o.num_frames = 120;
  o.noise_px = 0.01;
  auto s = MakeMappingSynth(o);
  s.session.cameras[2].params[1] *= 1.005;
  const Certificate floored = Certify(s.session).cert;
  EXPECT_NE(floored.verdict, Verdict::kFailed);
  EXPECT_DOUBLE_EQ(floored.judged_noise_px, 0.05);
  CertificateOptions none;
  none.min_noise_px = 0.0;
  const Certificate raw = Certify(s.session, {}, none).cert;
  EXPECT_EQ(raw.verdict, Verdict::kFailed);  // what the floor is for
  EXPECT_TRUE(HasReason(raw, "failed: camera cam2 reprojects at"));
  EXPECT_LT(raw.final_rms_px, 0.05);
}

// The held-out rule's failure needs an excess that matters at the markers too. Item 4's
// recalibration (model-fit corners, 0.03 px noise; cameras good to 0.5 mm) had a camera whose
// held-out frames were 2.5x its fit, 0.097 px over it (above 1.5 x the 0.05 px floor), which is
// 0.15 mm at 0.9 m: suspect, not failed. The same pixels 3x further away (0.44 mm) fail.
TEST(MappingCertificate, HeldOutExcessFailsOnlyWhenItMattersAtTheMarkers) {
  for (const double m_per_px : {1.5e-3, 4.5e-3}) {
    Certificate c;
    c.noise_px = 0.03;
    c.held_out_done = true;
    CertificateEntry cam;
    cam.id = "cam1";
    cam.held_out_observations = 400;
    cam.held_out_fit_rms_px = 0.045;
    cam.held_out_rms_px = 0.1125;
    cam.held_out_ratio = 2.5;
    cam.held_out_fit_rms_m = m_per_px * cam.held_out_fit_rms_px;
    cam.held_out_rms_m = m_per_px * cam.held_out_rms_px;
    c.cameras.push_back(cam);
    certificate::Judge(MapperResult{}, CertificateOptions{}, &c);
    const double excess_mm = 1e3 * m_per_px * std::sqrt(0.1125 * 0.1125 - 0.045 * 0.045);
    SCOPED_TRACE(excess_mm);
    ASSERT_EQ(c.reasons.size(), 1u);
    EXPECT_TRUE(HasReason(c, "camera cam1: frame sets left out of the fit"));
    EXPECT_TRUE(HasReason(c, "mm at the markers"));
    EXPECT_EQ(c.verdict, excess_mm < 0.25 ? Verdict::kSuspect : Verdict::kFailed);
    CertificateOptions px_only;  // the pixel rules alone fail both
    px_only.failed_held_out_excess_m = 0.0;
    Certificate d = c;
    d.reasons.clear(), d.record_next.clear();
    certificate::Judge(MapperResult{}, px_only, &d);
    EXPECT_EQ(d.verdict, Verdict::kFailed);
  }
}

// A sheet printed 0.4 % large: the nominal side makes every length 0.4 % short; the measured
// distance between two marker centres restores it (issue 9 item 5).
TEST(MeasuredScale, MeasuredCentreDistanceFixesAPrinterScale) {
  MappingSynthOptions o;
  o.num_frames = 120;
  auto s = MakeMappingSynth(o);
  s.session.marker_size /= 1.004;  // the truth is 1.004 x the nominal side
  auto r = RunMapper(s.session, {});
  ASSERT_TRUE(r.ok()) << r.error().message;
  const double before = synth::CompareWithTruth(s, *r).camera_max_m;
  const auto* t0 = s.truth.objects[0].Find(0);
  const auto* t5 = s.truth.objects[0].Find(5);
  ASSERT_TRUE(t0 && t5);
  const double truth_m =
      (t0->object_from_marker.translation - t5->object_from_marker.translation).norm();
  auto m = ParseMeasuredLength("0-5:" + std::to_string(truth_m));
  ASSERT_TRUE(m.ok()) << m.error().message;
  auto sc = ApplyMeasuredScale(*m, &*r);
  ASSERT_TRUE(sc.ok()) << sc.error().message;
  const double after = synth::CompareWithTruth(s, *r).camera_max_m;
  std::printf("scale x%.5f, cameras %.3f mm -> %.3f mm\n", sc->scale, before * 1e3, after * 1e3);
  EXPECT_NEAR(sc->scale, 1.004, 0.0005);
  EXPECT_GT(before, 2e-3);  // 0.4 % of ~0.9 m
  EXPECT_LT(after, 1e-3);
  EXPECT_NEAR(r->calibration.objects[0].Find(3)->size, o.marker_size, 0.0005 * o.marker_size);
}

TEST(MeasuredScale, ParseRefusesMalformed) {
  EXPECT_TRUE(ParseMeasuredLength("3-7:0.1203").ok());
  EXPECT_EQ(ParseMeasuredLength("7:0.04")->marker_b, -1);
  for (const char* bad : {"3-7", "3-7:", "3-7:-1", "3-3:0.1", "a-7:0.1", "3-7:0.1x", ":0.1"})
    EXPECT_FALSE(ParseMeasuredLength(bad).ok()) << bad;
  MapperResult empty;
  EXPECT_FALSE(ApplyMeasuredScale(*ParseMeasuredLength("3:0.1"), &empty).ok());
}

TEST(MappingCertificate, OptionsCheck) {
  CertificateOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.held_out_block_s = 0.5;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("held_out_block_s"), std::string::npos);
  o = {};
  o.failed_rms_over_noise = 1.2;  // below the suspect bound
  EXPECT_FALSE(o.Check(&why));
  o = {};
  o.failed_held_out_excess_m = 0.25;  // metres, not millimetres
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("failed_held_out_excess_m"), std::string::npos);
}

}  // namespace
}  // namespace mct
