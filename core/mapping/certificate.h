// The recalibration's certificate (issue 9 item 3): does the result deserve trust? Computed after
// RunMapper from the session and its result, without changing that result:
// - the corner noise of the data, estimated from each detection's own planar fit (its 8 corner
//   coordinates against a 6-dof marker pose: 2 residual degrees of freedom per detection, robust
//   median), independent of the bundle adjustment, of the other cameras and of the rig;
// - the final RMS against that noise;
// - a held-out check: contiguous blocks (>= 1 s) of frame sets are left out of a re-fit of the
//   map and rig (a bundle adjustment of the other frames, started from the result), then posed
//   with that map and rig fixed; their RMS per camera / marker is set beside the fit's;
// - posed and dropped frame sets, IPPE re-solved frames;
// and a verdict ok | suspect | failed with reasons in plain words and what to record next.
#pragma once

#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/mapping/mapper.h"
#include "core/markers/detection.h"

namespace mct {

enum class Verdict { kOk = 0, kSuspect = 1, kFailed = 2 };
const char* VerdictName(Verdict v);  // "ok", "suspect", "failed"

struct CertificateOptions {
  bool held_out = true;  // false: skip the held-out check (its re-fit costs a BA)
  // The certificate's other measurements on a second thread beside the held-out check (the same
  // result bit for bit: ComputeCertificate); false: all on the calling thread.
  bool parallel = true;
  double held_out_block_s = 1.0;    // each held-out block spans at least this much time
  double held_out_fraction = 0.15;  // of the recording's duration, in all blocks
  // Final RMS over the estimated noise (both 2-D corner RMS). With an exact model the fit can
  // only be below the noise (it absorbs 6 dof per frame and the map / rig); above it is model
  // error (lens, sync, a bent object) or a wrong optimum.
  // Applied to the whole fit and to each camera's (fit RMS over that camera's own noise: one bad
  // camera among five barely moves the total; measured 1.75x for a 3 % aspect error of fy).
  double suspect_rms_over_noise = 1.5;
  double failed_rms_over_noise = 3.0;
  // The noise the fit is judged against is at least this (px, 2-D corner RMS): a detection's
  // own fit cannot see an error that moves or scales its marker as a whole, so corners far more
  // precise than that (the whole-marker model fit's ~0.02 px on sharp renders) would fail a
  // calibration that meets its targets for a few hundredths of a pixel of such error (measured:
  // supersample 8, 0.034 % / 0.63 mm, a camera at 0.079 px over its 0.018 px noise). 0: none.
  double min_noise_px = kCornerNoiseFloorPx;
  // Held-out over fit RMS per camera / marker. With an exact model both estimate the same noise
  // (the ratio's sampling spread is a few % at the held-out counts here), so a ratio above 1 is
  // the error of the map and rig where they were not fitted.
  double suspect_held_out_ratio = 1.5;
  double failed_held_out_ratio = 2.0;
  // ... but a held-out excess sqrt(ho^2 - fit^2) below this multiple of the noise is no failure:
  // a camera that fits 4x below the noise (few observations, many parameters) may double on
  // held-out frames and still sit at the noise.
  double failed_held_out_excess_over_noise = 1.5;
  // ... nor one below this at the observed markers (m, the excess scaled by each detection's
  // depth / focal length): corners precise to a few hundredths of a pixel make 2x their fit of
  // an error far below what a tracker of sub-millimetre accuracy can see (measured: a calibration
  // good to 0.5 mm whose held-out frames were 0.1 px, 0.15 mm, over their fit). 0: none.
  double failed_held_out_excess_m = 0.25e-3;
  int min_held_out_observations = 20;  // per camera / marker, to judge its held-out ratio
  // A marker seen together with another mapped marker in fewer images than this has its place on
  // the object from few views (the paper's tau_n, eq. 16: the count below which a marker-pair
  // link is penalised as unreliable).
  int min_co_visible_images = 10;
  // Frame sets with a detection: posed fraction below these.
  double suspect_posed_fraction = 0.95;
  double failed_posed_fraction = 0.8;
  // Frame sets re-solved from another IPPE solution after the BA (flips), of those posed.
  double suspect_flip_fraction = 0.05;
  // The detections contradict the solution (mapping::CheckBasins): more of them decisively
  // prefer another IPPE basin than prefer the solution's, and more than this fraction of them
  // (a mirrored optimum; the mapper re-initialises on the same test first).
  double failed_contradicted_fraction = 0.05;
  bool Check(std::string* why) const;
};

struct CertificateEntry {  // one camera or marker
  std::string id;
  int fit_observations = 0;   // detections
  double fit_rms_px = 0.0;    // the result's (all frames)
  double noise_px = 0.0;      // cameras: the noise estimate from this camera's detections
  double image_rms_px = 0.0;  // cameras: its images posed alone against the map (see below)
  int held_out_observations = 0;
  double held_out_fit_rms_px = 0.0;  // the held-out re-fit's, on the frames it was fitted to
  double held_out_rms_px = 0.0;      // the held-out frames, posed with that map and rig fixed
  double held_out_ratio = 0.0;       // held_out_rms_px / held_out_fit_rms_px (0: not judged)
  // The same two at the observed markers: each corner's error x its marker's depth / focal length.
  double held_out_fit_rms_m = 0.0;
  double held_out_rms_m = 0.0;
  int co_visible_images = 0;  // markers: images where it is seen with another mapped marker
};

struct Certificate {
  Verdict verdict = Verdict::kOk;
  std::vector<std::string> reasons;      // why not ok, plain words (empty when ok)
  std::vector<std::string> record_next;  // what to record to do better
  double noise_px = 0.0;                 // estimated corner noise, 2-D RMS per corner
  int noise_detections = 0;              // detections it was estimated from
  double final_rms_px = 0.0;
  double judged_noise_px = 0.0;  // max(noise_px, CertificateOptions::min_noise_px)
  double rms_over_noise = 0.0;   // final_rms_px / judged_noise_px
  // Each camera image posed alone against the result's marker map (6 dof per image, Huber as
  // the BA): its RMS holds the map's and intrinsics' errors but not the rig's or the cameras'
  // synchronisation. final >> image ~ noise: the cameras disagree (not synchronous, rig moved).
  double image_rms_px = 0.0;
  int frames_total = 0;
  int frames_with_detections = 0;
  int frames_posed = 0;
  double posed_fraction = 0.0;  // frames_posed / frames_with_detections
  int frames_dropped = 0;       // frame sets with detections that were not posed
  int frames_flipped = 0;       // re-solved from another IPPE solution after the BA
  int basin_detections = 0;     // mapped detections of posed frames judged by CheckBasins
  int basin_for = 0;            // ... whose own fits decisively prefer the solution's basin
  int basin_against = 0;        // ... decisively prefer another basin
  bool held_out_done = false;
  std::string held_out_note;  // why it was not done, when !held_out_done
  int held_out_blocks = 0;
  int held_out_frames = 0;        // frame sets left out
  int held_out_frames_posed = 0;  // ... that the fixed map and rig posed
  double held_out_rms_px = 0.0;   // all held-out detections
  std::vector<CertificateEntry> cameras;
  std::vector<CertificateEntry> markers;
};

// Fails only on inconsistent input (a result that is not of this session, bad options).
// hypotheses (may be null): RunMapper's for this session and options, to save rebuilding them
// (~8 % of a recalibration).
Result<Certificate> ComputeCertificate(const DetectionSession& session, const MapperResult& result,
                                       const MapperOptions& mapper,
                                       const CertificateOptions& options,
                                       const mapping::HypothesisSet* hypotheses = nullptr);

}  // namespace mct
