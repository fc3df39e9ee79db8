// The certificate's verdict: each rule compares a measurement with a bound of CertificateOptions
// and, when it trips, says in plain words what was seen, what it means and what to record next.
#include <cmath>
#include <cstdio>
#include <string>

#include "core/mapping/certificate_internal.h"

namespace mct {
namespace {

std::string Fmt(const char* format, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, a, b, c, d);
  return buf;
}

struct Judgement {
  Certificate* c;
  void Add(Verdict v, const std::string& reason, const std::string& next) {
    if (v > c->verdict) c->verdict = v;
    c->reasons.push_back(std::string(VerdictName(v)) + ": " + reason);
    if (!next.empty()) {
      for (const auto& n : c->record_next)
        if (n == next) return;
      c->record_next.push_back(next);
    }
  }
};

void JudgeRms(const CertificateOptions& o, Judgement* j) {
  const Certificate& c = *j->c;
  if (c.noise_px <= 0.0) return;
  const double r = c.rms_over_noise;
  if (r <= o.suspect_rms_over_noise) return;
  // Where the excess comes from: each image posed alone against the map (the rig and the other
  // cameras left out). When that holds less than half the final squared error, the cameras
  // disagree with each other more than any one of them disagrees with the map.
  const bool images_fit = c.image_rms_px * c.image_rms_px < 0.5 * c.final_rms_px * c.final_rms_px;
  const std::string cause =
      images_fit
          ? Fmt("; each camera image alone fits the marker map at %.3f px, so most of it is the "
                "cameras disagreeing with each other: they are probably not synchronous (a moving "
                "object or "
                "rig) or the rig moved during the recording",
                c.image_rms_px)
          : Fmt("; each camera image alone fits the marker map at %.3f px too: a wrong "
                "optimum of ambiguous marker poses, wrong intrinsics or a bent object",
                c.image_rms_px);
  j->Add(r > o.failed_rms_over_noise ? Verdict::kFailed : Verdict::kSuspect,
         Fmt("the final reprojection RMS %.3f px is %.1fx the corner noise %.3f px estimated from "
             "the detections themselves: the solution does not explain the data",
             c.final_rms_px, r, c.noise_px) +
             cause,
         images_fit ? "synchronise the cameras (hardware trigger) or move the object slowly; "
                      "keep the cameras fixed during the recording"
                    : "record views where each camera sees several markers at once, larger in "
                      "the image and at an angle (not face-on); check the cameras' intrinsics");
}

// One camera's fit against its own noise: a camera whose intrinsics are wrong fits worse than
// its corners' noise while the others do not.
void JudgeCameraRms(const CertificateOptions& o, const CertificateEntry& e, Judgement* j) {
  if (e.noise_px <= 0.0 || e.fit_observations == 0) return;
  const double r = e.fit_rms_px / e.noise_px;
  if (r <= o.suspect_rms_over_noise) return;
  j->Add(r > o.failed_rms_over_noise ? Verdict::kFailed : Verdict::kSuspect,
         "camera " + e.id +
             Fmt(" reprojects at %.3f px, %.1fx the corner noise %.3f px of its own detections: "
                 "its intrinsics (focal lengths, principal point, distortion) or its "
                 "synchronisation are probably wrong",
                 e.fit_rms_px, r, e.noise_px),
         "check camera " + e.id +
             "'s intrinsic calibration (or recalibrate with --refine-intrinsics) and its "
             "synchronisation with the others");
}

void JudgeHeldOut(const CertificateOptions& o, bool is_camera, const CertificateEntry& e,
                  Judgement* j) {
  if (e.held_out_ratio <= o.suspect_held_out_ratio) return;
  const double noise = j->c->noise_px;
  const double excess = std::sqrt(std::max(
      0.0, e.held_out_rms_px * e.held_out_rms_px - e.held_out_fit_rms_px * e.held_out_fit_rms_px));
  const bool failed = e.held_out_ratio > o.failed_held_out_ratio &&
                      excess > o.failed_held_out_excess_over_noise * noise;
  const std::string what = (is_camera ? "camera " : "marker ") + e.id;
  j->Add(failed ? Verdict::kFailed : Verdict::kSuspect,
         what +
             Fmt(": frame sets left out of the fit reproject at %.3f px, %.1fx the %.3f px of "
                 "the frames fitted (an excess of %.3f px",
                 e.held_out_rms_px, e.held_out_ratio, e.held_out_fit_rms_px, excess) +
             Fmt(" against a corner noise of %.3f px): the calibration fits the frames it was "
                 "made from but does not predict others as well",
                 noise),
         is_camera ? "record longer, moving the object through all of camera " + e.id +
                         "'s view, so that every part of its image is seen in many frame sets"
                   : "record more views of marker " + e.id +
                         " together with its neighbours, from several cameras");
}

}  // namespace

namespace certificate {

void Judge(const MapperResult& result, const CertificateOptions& o, Certificate* c) {
  Judgement j{c};
  c->verdict = Verdict::kOk;
  JudgeRms(o, &j);
  for (const CertificateEntry& e : c->cameras) JudgeCameraRms(o, e, &j);
  if (c->frames_with_detections > 0 && c->posed_fraction < o.suspect_posed_fraction)
    j.Add(c->posed_fraction < o.failed_posed_fraction ? Verdict::kFailed : Verdict::kSuspect,
          Fmt("only %.0f of %.0f frame sets with detections were posed (%.0f %%)", c->frames_posed,
              c->frames_with_detections, 100.0 * c->posed_fraction),
          "record views where each camera sees several markers of the object at once, at an "
          "angle; frames with one small face-on marker cannot be posed reliably");
  if (c->frames_posed > 0 && c->frames_flipped > o.suspect_flip_fraction * c->frames_posed)
    j.Add(Verdict::kSuspect,
          Fmt("%.0f of %.0f posed frame sets had to be re-solved from the other IPPE solution "
              "(mirror-ambiguous marker poses)",
              c->frames_flipped, c->frames_posed),
          "record with larger markers in the image, or more cameras seeing the object at once");
  for (const CertificateEntry& e : c->cameras) JudgeHeldOut(o, true, e, &j);
  for (const CertificateEntry& e : c->markers) JudgeHeldOut(o, false, e, &j);
  for (const CertificateEntry& e : c->markers)
    if (e.co_visible_images < o.min_co_visible_images)
      j.Add(Verdict::kSuspect,
            "marker " + e.id + " is seen together with another marker of the object in only " +
                std::to_string(e.co_visible_images) +
                " images: its place on the object rests on few views (too few co-visible "
                "markers)",
            "record views where each camera sees marker " + e.id +
                " together with its neighbours on the object");
  for (const CameraReport& r : result.summary.cameras)
    if (!r.mapped)
      j.Add(Verdict::kSuspect, "camera " + r.id + " is not calibrated: " + r.why_not, "");
  for (const MarkerReport& r : result.summary.markers)
    if (!r.mapped && r.observations >= 0 && r.why_not.find("false detection") == std::string::npos)
      j.Add(Verdict::kSuspect, "marker " + std::to_string(r.id) + " is not mapped: " + r.why_not,
            "");
}

}  // namespace certificate

bool CertificateOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(held_out_block_s >= 1.0)) return fail("held_out_block_s must be >= 1 (s)");
  if (!(held_out_fraction > 0.0 && held_out_fraction < 0.5))
    return fail("held_out_fraction must be in (0, 0.5)");
  if (!(suspect_rms_over_noise >= 1.0 && failed_rms_over_noise >= suspect_rms_over_noise))
    return fail("need 1 <= suspect_rms_over_noise <= failed_rms_over_noise");
  if (!(suspect_held_out_ratio >= 1.0 && failed_held_out_ratio >= suspect_held_out_ratio))
    return fail("need 1 <= suspect_held_out_ratio <= failed_held_out_ratio");
  if (!(failed_held_out_excess_over_noise >= 0.0))
    return fail("failed_held_out_excess_over_noise must be >= 0");
  if (min_co_visible_images < 0) return fail("min_co_visible_images must be >= 0");
  if (min_held_out_observations < 1) return fail("min_held_out_observations must be >= 1");
  if (!(failed_posed_fraction >= 0.0 && failed_posed_fraction <= suspect_posed_fraction &&
        suspect_posed_fraction <= 1.0))
    return fail("need 0 <= failed_posed_fraction <= suspect_posed_fraction <= 1");
  if (!(suspect_flip_fraction >= 0.0)) return fail("suspect_flip_fraction must be >= 0");
  return true;
}

}  // namespace mct
