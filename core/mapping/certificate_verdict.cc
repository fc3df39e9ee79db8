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

// The images posed alone against the map (rig and other cameras left out) hold less than half
// of the fit's squared error: the cameras disagree with each other more than any one of them
// disagrees with the map (unsynchronised cameras on a moving object, or a camera that moved).
bool CamerasDisagree(double image_rms_px, double fit_rms_px) {
  return image_rms_px * image_rms_px < 0.5 * fit_rms_px * fit_rms_px;
}

// The held-out check passed for the camera (or every camera when id is empty): the result
// predicts frame sets it was not fitted to as well as its own.
bool HeldOutHolds(const Certificate& c, const CertificateOptions& o, const std::string& id) {
  if (!c.held_out_done) return false;
  bool any = false;
  for (const CertificateEntry& e : c.cameras) {
    if (!id.empty() && e.id != id) continue;
    if (e.held_out_ratio <= 0.0) {
      if (!id.empty()) return false;
      continue;
    }
    any = true;
    if (e.held_out_ratio > o.suspect_held_out_ratio) return false;
  }
  return any;
}

// A fit far above the noise fails, unless the excess is the cameras' disagreement and the
// held-out frames show it to be stationary (the result predicts unseen frames as well as its
// own): then the calibration is not shown wrong, only not certified at the noise level.
// Measured on the real recordings: tagslam 13.6x with images alone at 0.34 px of 1.70 and
// held-out ratios 0.78-1.30, caliscope 7.3x with images alone at 0.26 px of 1.33; both are
// moving (rig / hand-held board) with cameras not exactly synchronous, and both results match
// or beat their recordings' own calibrations (docs/realdata.md).
Verdict RmsVerdict(double ratio, bool disagree, bool held_out_holds, const CertificateOptions& o) {
  if (ratio <= o.suspect_rms_over_noise) return Verdict::kOk;
  if (ratio <= o.failed_rms_over_noise || (disagree && held_out_holds)) return Verdict::kSuspect;
  return Verdict::kFailed;
}

std::string DisagreeCause(bool disagree, bool held_out_holds, double image_rms_px,
                          const std::string& who) {
  if (!disagree)
    return "; " + who +
           Fmt(" images posed alone against the marker map fit at %.3f px too: a wrong optimum "
               "of ambiguous marker poses, wrong intrinsics or a bent object",
               image_rms_px);
  std::string s = "; " + who +
                  Fmt(" images posed alone against the marker map fit at %.3f px, so most of it "
                      "is the cameras disagreeing with each other: probably not synchronous (a "
                      "moving object or rig), or a camera moved",
                      image_rms_px);
  if (held_out_holds)
    s += "; frame sets left out of the fit reproject as well as the fitted ones, so the "
         "calibration is not shown wrong, but its accuracy is not certified at the noise level";
  return s;
}

// The noise a fit is judged against (CertificateOptions::min_noise_px), and how it is said.
double Judged(double noise, const CertificateOptions& o) { return std::max(noise, o.min_noise_px); }
std::string JudgedNote(double noise, const CertificateOptions& o) {
  return noise < o.min_noise_px ? Fmt(" (judged against its floor %.3f px)", o.min_noise_px) : "";
}

void JudgeRms(const CertificateOptions& o, Judgement* j) {
  const Certificate& c = *j->c;
  if (c.noise_px <= 0.0) return;
  const double r = c.rms_over_noise;
  const bool disagree = CamerasDisagree(c.image_rms_px, c.final_rms_px);
  const bool holds = HeldOutHolds(c, o, "");
  const Verdict v = RmsVerdict(r, disagree, holds, o);
  if (v == Verdict::kOk) return;
  j->Add(v,
         Fmt("the final reprojection RMS %.3f px is %.1fx the corner noise %.3f px estimated from "
             "the detections themselves",
             c.final_rms_px, r, c.noise_px) +
             JudgedNote(c.noise_px, o) + ": the solution does not explain the data" +
             DisagreeCause(disagree, holds, c.image_rms_px, "the cameras'"),
         disagree ? "synchronise the cameras (hardware trigger) or move the object slowly; "
                    "keep the cameras fixed during the recording"
                  : "record views where each camera sees several markers at once, larger in "
                    "the image and at an angle (not face-on); check the cameras' intrinsics");
}

// One camera's fit against its own noise: a camera whose intrinsics are wrong fits worse than
// its corners' noise while the others do not. Once the whole fit is judged, only a camera that
// stands out (1.5x the whole fit's ratio) is named: the others share the whole fit's cause.
void JudgeCameraRms(const CertificateOptions& o, const CertificateEntry& e, Judgement* j) {
  if (e.noise_px <= 0.0 || e.fit_observations == 0) return;
  const double r = e.fit_rms_px / Judged(e.noise_px, o);
  const double whole = j->c->rms_over_noise;
  if (whole > o.suspect_rms_over_noise && r <= 1.5 * whole) return;
  const bool disagree = CamerasDisagree(e.image_rms_px, e.fit_rms_px);
  const bool holds = HeldOutHolds(*j->c, o, e.id);
  const Verdict v = RmsVerdict(r, disagree, holds, o);
  if (v == Verdict::kOk) return;
  j->Add(v,
         "camera " + e.id +
             Fmt(" reprojects at %.3f px, %.1fx the corner noise %.3f px of its own detections",
                 e.fit_rms_px, r, e.noise_px) +
             JudgedNote(e.noise_px, o) + DisagreeCause(disagree, holds, e.image_rms_px, "its"),
         disagree ? "check that camera " + e.id +
                        " is synchronised with the others and did not move during the recording"
                  : "check camera " + e.id +
                        "'s intrinsic calibration (or recalibrate with --refine-intrinsics)");
}

void JudgeHeldOut(const CertificateOptions& o, bool is_camera, const CertificateEntry& e,
                  Judgement* j) {
  if (e.held_out_ratio <= o.suspect_held_out_ratio) return;
  const double noise = Judged(j->c->noise_px, o);
  auto excess_of = [](double held, double fit) {
    return std::sqrt(std::max(0.0, held * held - fit * fit));
  };
  const double excess = excess_of(e.held_out_rms_px, e.held_out_fit_rms_px);
  const double excess_m = excess_of(e.held_out_rms_m, e.held_out_fit_rms_m);
  const bool failed = e.held_out_ratio > o.failed_held_out_ratio &&
                      excess > o.failed_held_out_excess_over_noise * noise &&
                      excess_m > o.failed_held_out_excess_m;
  const std::string what = (is_camera ? "camera " : "marker ") + e.id;
  j->Add(failed ? Verdict::kFailed : Verdict::kSuspect,
         what +
             Fmt(": frame sets left out of the fit reproject at %.3f px, %.1fx the %.3f px of "
                 "the frames fitted (an excess of %.3f px",
                 e.held_out_rms_px, e.held_out_ratio, e.held_out_fit_rms_px, excess) +
             Fmt(" against a corner noise of %.3f px, %.2f mm at the markers): the calibration "
                 "fits the frames it was made from but does not predict others as well",
                 noise, 1e3 * excess_m),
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
  if (c->basin_against > c->basin_for &&
      c->basin_against > o.failed_contradicted_fraction * c->basin_detections)
    j.Add(Verdict::kFailed,
          Fmt("%.0f of the %.0f detections fit their own corners decisively better in another IPPE "
              "solution than in the calibration's, only %.0f decisively better in it: a mirrored "
              "solution (small or distant markers, each pose ambiguous), not the object and rig "
              "seen",
              c->basin_against, c->basin_detections, c->basin_for),
          "record with larger markers in the image, seen at an angle, or more cameras seeing the "
          "object at once");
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
    // A marker seen too rarely to map is most likely a false detection (mapper.h), not a flaw.
    if (!r.mapped && r.why_not.find("false detection") == std::string::npos)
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
  if (!(failed_contradicted_fraction >= 0.0))
    return fail("failed_contradicted_fraction must be >= 0 (>= 1: never)");
  if (!(held_out_fraction > 0.0 && held_out_fraction < 0.5))
    return fail("held_out_fraction must be in (0, 0.5)");
  if (!(suspect_rms_over_noise >= 1.0 && failed_rms_over_noise >= suspect_rms_over_noise))
    return fail("need 1 <= suspect_rms_over_noise <= failed_rms_over_noise");
  if (!(suspect_held_out_ratio >= 1.0 && failed_held_out_ratio >= suspect_held_out_ratio))
    return fail("need 1 <= suspect_held_out_ratio <= failed_held_out_ratio");
  if (!(min_noise_px >= 0.0)) return fail("min_noise_px must be >= 0");
  if (!(failed_held_out_excess_over_noise >= 0.0))
    return fail("failed_held_out_excess_over_noise must be >= 0");
  if (!(failed_held_out_excess_m >= 0.0 && failed_held_out_excess_m < 0.1))
    return fail("failed_held_out_excess_m must be in [0, 0.1) (m)");
  if (min_co_visible_images < 0) return fail("min_co_visible_images must be >= 0");
  if (min_held_out_observations < 1) return fail("min_held_out_observations must be >= 1");
  if (!(failed_posed_fraction >= 0.0 && failed_posed_fraction <= suspect_posed_fraction &&
        suspect_posed_fraction <= 1.0))
    return fail("need 0 <= failed_posed_fraction <= suspect_posed_fraction <= 1");
  if (!(suspect_flip_fraction >= 0.0)) return fail("suspect_flip_fraction must be >= 0");
  return true;
}

}  // namespace mct
