// Two certificates equal bit for bit, every field (the parallel parts of ComputeCertificate
// against the serial run: test_mapping_certificate.cc, test_mapping_parallel.cc).
#pragma once

#include <vector>

#include <gtest/gtest.h>

#include "core/mapping/certificate.h"

namespace mct::testing {

inline void ExpectSameEntries(const std::vector<CertificateEntry>& a,
                              const std::vector<CertificateEntry>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    SCOPED_TRACE(a[k].id);
    EXPECT_EQ(a[k].id, b[k].id);
    EXPECT_EQ(a[k].fit_observations, b[k].fit_observations);
    EXPECT_EQ(a[k].fit_rms_px, b[k].fit_rms_px);
    EXPECT_EQ(a[k].noise_px, b[k].noise_px);
    EXPECT_EQ(a[k].image_rms_px, b[k].image_rms_px);
    EXPECT_EQ(a[k].held_out_observations, b[k].held_out_observations);
    EXPECT_EQ(a[k].held_out_fit_rms_px, b[k].held_out_fit_rms_px);
    EXPECT_EQ(a[k].held_out_fit_rms_m, b[k].held_out_fit_rms_m);
    EXPECT_EQ(a[k].held_out_rms_m, b[k].held_out_rms_m);
    EXPECT_EQ(a[k].held_out_rms_px, b[k].held_out_rms_px);
    EXPECT_EQ(a[k].held_out_ratio, b[k].held_out_ratio);
    EXPECT_EQ(a[k].co_visible_images, b[k].co_visible_images);
  }
}

inline void ExpectSameCertificate(const Certificate& a, const Certificate& b) {
  EXPECT_EQ(a.verdict, b.verdict);
  EXPECT_EQ(a.reasons, b.reasons);
  EXPECT_EQ(a.record_next, b.record_next);
  EXPECT_EQ(a.noise_px, b.noise_px);
  EXPECT_EQ(a.noise_detections, b.noise_detections);
  EXPECT_EQ(a.rms_over_noise, b.rms_over_noise);
  EXPECT_EQ(a.image_rms_px, b.image_rms_px);
  EXPECT_EQ(a.frames_posed, b.frames_posed);
  EXPECT_EQ(a.basin_detections, b.basin_detections);
  EXPECT_EQ(a.basin_for, b.basin_for);
  EXPECT_EQ(a.basin_against, b.basin_against);
  EXPECT_EQ(a.held_out_done, b.held_out_done);
  EXPECT_EQ(a.held_out_note, b.held_out_note);
  EXPECT_EQ(a.held_out_blocks, b.held_out_blocks);
  EXPECT_EQ(a.held_out_frames, b.held_out_frames);
  EXPECT_EQ(a.held_out_frames_posed, b.held_out_frames_posed);
  EXPECT_EQ(a.held_out_rms_px, b.held_out_rms_px);
  ExpectSameEntries(a.cameras, b.cameras);
  ExpectSameEntries(a.markers, b.markers);
}

}  // namespace mct::testing
