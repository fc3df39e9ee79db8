// The mapper's work outside the bundle adjustment on several threads (core/mapping/parallel.h,
// MapperOptions::geometry_threads): the loop itself, and the mapper, the certificate and the
// rigidity check giving the same result bit for bit on 1, 2 and 3 threads (3: chunks that do
// not split evenly) on sessions that exercise the resection, the re-checks and the retries.
#include <atomic>
#include <cmath>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/mapping/certificate.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/mapping/multi_object.h"
#include "core/mapping/parallel.h"
#include "tests/support/certificate_match.h"
#include "tests/support/mapping_synth.h"
#include "tests/support/sanitizer.h"

namespace mct {
namespace {

using synth::MakeMappingSynth;
using synth::MappingSynthOptions;

TEST(MappingParallel, EveryIndexOnceForAnyThreadsAndChunk) {
  for (int n : {0, 1, 7, 64, 1001})
    for (int chunk : {1, 3, 16, 5000})
      for (int threads : {1, 2, 3, 8}) {
        std::vector<int> seen(n, 0);
        std::atomic<int> calls{0};
        mapping::ForChunks(n, chunk, threads, [&](int begin, int end) {
          ++calls;
          EXPECT_EQ(begin % chunk, 0);
          EXPECT_LE(end - begin, chunk);
          for (int i = begin; i < end; ++i) ++seen[i];
        });
        EXPECT_EQ(calls.load(), (n + chunk - 1) / chunk) << n << " " << chunk << " " << threads;
        for (int i = 0; i < n; ++i) ASSERT_EQ(seen[i], 1) << i << " of " << n;
      }
}

// A throwing item does not end the process (no exception leaves a worker thread): the first
// failing chunk's exception, by index, reaches the caller after every chunk has run.
TEST(MappingParallel, TheFirstChunksExceptionReachesTheCaller) {
  for (int threads : {1, 2, 3}) {
    std::vector<int> done(40, 0);
    try {
      mapping::ForEachIndex(
          40, threads,
          [&](int i) {
            if (i == 9 || i == 30) throw std::runtime_error("item " + std::to_string(i));
            done[i] = 1;
          },
          /*chunk=*/4);
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "item 9");
    }
    // Every other chunk ran before the caller rethrew (the serial loop stops at the throw).
    if (threads > 1) {
      for (int i : {0, 20, 39}) EXPECT_EQ(done[i], 1) << i;
    }
  }
}

TEST(MappingParallel, ZeroThreadsIsOnePerCore) {
  EXPECT_GE(mapping::ResolveThreads(0), 1);
  EXPECT_EQ(mapping::ResolveThreads(3), 3);
}

bool SameBits(const Rigid3d& a, const Rigid3d& b) {
  return std::memcmp(a.rotation.coeffs().data(), b.rotation.coeffs().data(), 4 * sizeof(double)) ==
             0 &&
         std::memcmp(a.translation.data(), b.translation.data(), 3 * sizeof(double)) == 0;
}

void ExpectSameResult(const MapperResult& a, const MapperResult& b) {
  ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
  for (size_t i = 0; i < a.trajectory.size(); ++i) {
    EXPECT_EQ(a.trajectory[i].frame, b.trajectory[i].frame);
    EXPECT_TRUE(SameBits(a.trajectory[i].rig_from_object, b.trajectory[i].rig_from_object)) << i;
    EXPECT_EQ(a.trajectory[i].rms_px, b.trajectory[i].rms_px) << i;
  }
  ASSERT_EQ(a.calibration.cameras.size(), b.calibration.cameras.size());
  for (size_t i = 0; i < a.calibration.cameras.size(); ++i)
    EXPECT_TRUE(SameBits(a.calibration.cameras[i].rig_from_camera,
                         b.calibration.cameras[i].rig_from_camera));
  ASSERT_EQ(a.calibration.objects.size(), b.calibration.objects.size());
  for (size_t k = 0; k < a.calibration.objects.size(); ++k) {
    const auto &ma = a.calibration.objects[k].markers, &mb = b.calibration.objects[k].markers;
    ASSERT_EQ(ma.size(), mb.size());
    for (size_t i = 0; i < ma.size(); ++i)
      EXPECT_TRUE(SameBits(ma[i].object_from_marker, mb[i].object_from_marker));
  }
  const MapperSummary &sa = a.summary, &sb = b.summary;
  EXPECT_EQ(sa.initial_rms_px, sb.initial_rms_px);
  EXPECT_EQ(sa.final_rms_px, sb.final_rms_px);
  EXPECT_EQ(sa.iterations, sb.iterations);
  EXPECT_EQ(sa.frames_posed, sb.frames_posed);
  EXPECT_EQ(sa.size_free_detections, sb.size_free_detections);
  EXPECT_EQ(sa.skipped, sb.skipped);
  EXPECT_EQ(sa.warnings, sb.warnings);
  ASSERT_EQ(sa.cameras.size(), sb.cameras.size());
  for (size_t i = 0; i < sa.cameras.size(); ++i)
    EXPECT_EQ(sa.cameras[i].rms_px, sb.cameras[i].rms_px);
}

MapperResult Map(const DetectionSession& session, int threads) {
  MapperOptions o;
  o.geometry_threads = threads;
  auto r = RunMapper(session, o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? std::move(r).value() : MapperResult{};
}

// 2 cm markers on 3 cameras (test_mapping_seeds.cc's hard case): most detections ambiguous, so
// the first attempt ends in a mirrored optimum, the mapper re-initialises, and the re-check
// re-solves frames.
TEST(MappingParallel, MapperIsTheSameOnAnyNumberOfThreads) {
  MappingSynthOptions o;
  o.marker_size = 0.02;
  o.num_cameras = 3;
  o.num_frames = 120;
  o.seed = 29;  // one re-initialisation, seven frames re-solved
  const auto s = MakeMappingSynth(o);
  const MapperResult serial = Map(s.session, 1);
  const auto& skipped = serial.summary.skipped;
  ASSERT_TRUE(skipped.count("attempt: re-initialised after a high final RMS")) << "no retry";
  ASSERT_TRUE(
      skipped.count("frame: re-solved from another IPPE solution after the bundle "
                    "adjustment"))
      << "no re-solved frame";
  // Under TSan (the CI's threaded stage, ~10x slower) 3 threads only: 2 adds no other
  // interleaving of the chunks' writes, only 11 s of the stage.
  const std::vector<int> counts =
      mct::testing::UnderSanitizer() ? std::vector<int>{3} : std::vector<int>{2, 3};
  for (int threads : counts) {
    SCOPED_TRACE(std::to_string(threads) + " threads");
    ExpectSameResult(serial, Map(s.session, threads));
  }
}

// The IPPE poses solved on the threads, skipped detections (a duplicated id, a non-finite
// corner, a negative id) counted as on one.
TEST(MappingParallel, HypothesesAreTheSameOnAnyNumberOfThreads) {
  MappingSynthOptions o;
  o.num_frames = 60;
  auto s = MakeMappingSynth(o);
  auto& image = s.session.frames[4].cameras[0];
  ASSERT_GE(image.size(), 1u);
  image.push_back(image.front());
  auto& other = s.session.frames[6].cameras[1];
  ASSERT_GE(other.size(), 2u);
  other[0].corners[2].x() = std::nan("");
  other[1].id = -4;
  std::map<std::string, int> skipped_one, skipped_three;
  auto a = mapping::BuildHypotheses(s.session, 2.0, &skipped_one, 1);
  auto b = mapping::BuildHypotheses(s.session, 2.0, &skipped_three, 3);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(skipped_one, skipped_three);
  EXPECT_EQ(skipped_one.size(), 3u);
  EXPECT_EQ(a->frame_begin, b->frame_begin);
  EXPECT_EQ(a->marker_detections, b->marker_detections);
  ASSERT_EQ(a->detections.size(), b->detections.size());
  for (size_t k = 0; k < a->detections.size(); ++k) {
    const mapping::Detection &p = a->detections[k], &q = b->detections[k];
    EXPECT_TRUE(p.frame == q.frame && p.camera == q.camera && p.marker == q.marker) << k;
    EXPECT_TRUE(SameBits(p.camera_from_marker[0], q.camera_from_marker[0])) << k;
    EXPECT_TRUE(SameBits(p.camera_from_marker[1], q.camera_from_marker[1])) << k;
    EXPECT_EQ(p.ambiguity_ratio, q.ambiguity_ratio) << k;
    EXPECT_EQ(p.num_hypotheses, q.num_hypotheses) << k;
    EXPECT_EQ(p.num_solutions, q.num_solutions) << k;
  }
  // A malformed session fails the same way.
  s.session.cameras.pop_back();
  auto bad = mapping::BuildHypotheses(s.session, 2.0, &skipped_three, 3);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().message,
            mapping::BuildHypotheses(s.session, 2.0, &skipped_one, 1).error().message);
}

// The certificate of one result: its held-out check (a bundle adjustment, frame poses and
// re-checks), noise fits and images posed alone, all on 1 thread vs on 3 beside a second one.
TEST(MappingParallel, CertificateIsTheSameOnAnyNumberOfThreads) {
  MappingSynthOptions o;
  o.num_frames = 150;
  o.noise_px = 0.3;
  const auto s = MakeMappingSynth(o);
  MapperOptions one, three;
  one.geometry_threads = 1;
  three.geometry_threads = 3;
  mapping::HypothesisSet hyps;
  auto r = RunMapper(s.session, one, &hyps);
  ASSERT_TRUE(r.ok()) << r.error().message;
  CertificateOptions serial;
  serial.parallel = false;
  auto a = ComputeCertificate(s.session, *r, one, serial, &hyps);
  auto b = ComputeCertificate(s.session, *r, three, {}, &hyps);
  auto c = ComputeCertificate(s.session, *r, three, {});  // its own hypotheses, on 3 threads
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  ASSERT_TRUE(a->held_out_done);
  for (const Certificate* x : {&*b, &*c}) testing::ExpectSameCertificate(*a, *x);
}

// The rigidity check's pairs (two objects and a marker spinning on one: loose pairs too), and
// the several-object mapper from those pairs vs measuring its own.
TEST(MappingParallel, PairsAndObjectsAreTheSameOnAnyNumberOfThreads) {
  MappingSynthOptions o;
  o.num_objects = 2;
  o.spinning_marker = 3;
  o.spin_deg = 20.0;
  const auto s = MakeMappingSynth(o);
  RigidityOptions one, three;
  one.geometry_threads = 1;
  three.geometry_threads = 3;
  auto a = MeasurePairRigidity(s.session, one, 2.0);
  auto b = MeasurePairRigidity(s.session, three, 2.0);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  int loose = 0;
  for (size_t i = 0; i < a->size(); ++i) {
    const PairRigidity &p = (*a)[i], &q = (*b)[i];
    EXPECT_EQ(p.a, q.a);
    EXPECT_EQ(p.b, q.b);
    EXPECT_EQ(p.images, q.images);
    EXPECT_EQ(p.distance_mad_m, q.distance_mad_m);
    EXPECT_EQ(p.tolerance_m, q.tolerance_m);
    EXPECT_EQ(p.rotation_mad_deg, q.rotation_mad_deg);
    EXPECT_EQ(p.rotation_noise_ratio, q.rotation_noise_ratio);
    EXPECT_EQ(p.rigid, q.rigid);
    loose += !p.rigid;
  }
  EXPECT_GT(loose, 0);
  MultiObjectOptions mo;
  mo.mapper.geometry_threads = 1;
  mo.rigidity = one;
  auto own = RunMultiObjectMapper(s.session, mo);
  mo.mapper.geometry_threads = 3;
  mo.rigidity = three;
  auto given = RunMultiObjectMapper(s.session, mo, &*b);
  ASSERT_TRUE(own.ok() && given.ok()) << (own.ok() ? given.error().message : own.error().message);
  ASSERT_EQ(own->groups.size(), 2u);
  ASSERT_EQ(own->groups.size(), given->groups.size());
  for (size_t k = 0; k < own->groups.size(); ++k)
    EXPECT_EQ(own->groups[k].markers, given->groups[k].markers);
  ExpectSameResult(own->result, given->result);
}

}  // namespace
}  // namespace mct
