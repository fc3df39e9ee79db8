// mctrack recalibrate: detections (format B) or a layout-A folder -> calibration.yaml,
// trajectory.csv, summary.json (written as one set, config/output_set.h) and a readable summary on
// stdout.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "config/output_set.h"
#include "core/base/printable_text.h"
#include "core/mapping/certificate.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/mapper.h"
#include "core/mapping/measured_scale.h"
#include "core/markers/dictionary.h"
#include "tools/certificate_output.h"
#include "tools/cmd_objects.h"
#include "tools/common.h"
#include "tools/detect_folder.h"
#include "tools/detector_flags.h"
#include "tools/install_command.h"
#include "tools/install_response.h"
#include "tools/service_client.h"

namespace fs = std::filesystem;

namespace mct::tools {
namespace {

// Flags bound straight to the fields they set: the mapper's defaults are MapperOptions' own.
struct RecalibrateArgs {
  std::string input;
  std::string out;
  std::string dictionary;
  std::optional<double> marker_size;
  std::string marker_sizes;
  bool inverted = false;
  OfflineDetectorFlags detector;  // as `mctrack detect`'s; refused for a detections file
  std::string response_gamma;     // --response-gamma (image folders): as `mctrack detect`'s
  MapperOptions mapper;
  CertificateOptions certificate;
  std::string measured;  // --measured A-B:metres or A:metres
  bool overwrite = false;
  InstallArgs install;  // --install and its options (tools/install_command.h)
  std::string objects;  // --objects "tool1:0-7,tool2:10-17" (tools/cmd_objects.h)
  bool group_objects = true;
};

// What reading a detections file left out (also printed on stderr).
nlohmann::ordered_json ReadJson(const DetectionsReadSummary& r) {
  return {{"lines", r.lines},
          {"frames", r.frames},
          {"detections", r.detections},
          {"skipped_detections", r.skipped_detections},
          {"skipped_unknown_camera", r.skipped_unknown_camera},
          {"skipped_malformed", r.skipped_malformed},
          {"skipped_duplicate", r.skipped_duplicate},
          {"warning_count", r.warning_count},
          {"warnings", r.warnings}};
}

std::string SummaryJson(const std::string& input, const DetectionsReadSummary* read,
                        const MapperSummary& s, const Certificate& cert,
                        const std::optional<MeasuredScaleSummary>& scale) {
  nlohmann::ordered_json j = FitJson(input, s);
  if (read) j["read"] = ReadJson(*read);
  j["certificate"] = CertificateJson(cert);
  // The scale: nominal marker sides, or fixed from a measured length (issue 9 item 5).
  if (scale)
    j["certificate"]["scale"] = {{"source", "measured"},
                                 {"measured", scale->measured.text},
                                 {"measured_m", scale->measured.metres},
                                 {"estimated_m", scale->estimated_m},
                                 {"factor", scale->scale}};
  else
    j["certificate"]["scale"] = {{"source", "nominal marker sizes"}, {"factor", 1.0}};
  // Names (the input path) may be any bytes: invalid UTF-8 becomes U+FFFD instead of throwing.
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

void PrintSummary(const MapperSummary& s) {
  std::printf("frames: %d posed of %d   reprojection RMS: %.3f px (initial %.3f px)\n",
              s.frames_posed, s.frames_total, s.final_rms_px, s.initial_rms_px);
  std::printf("time: %.2f s initialisation, %.2f s bundle adjustment (%d iterations)\n",
              s.init_seconds, s.solve_seconds, s.iterations);
  std::printf("%-12s %8s %10s  %s\n", "camera", "obs", "rms_px", "");
  for (const auto& c : s.cameras)
    std::printf("%-12s %8d %10.3f  %s\n", c.id.c_str(), c.observations, c.rms_px,
                c.mapped ? "" : ("NOT MAPPED: " + c.why_not).c_str());
  std::printf("%-12s %8s %10s\n", "marker", "obs", "rms_px");
  for (const auto& m : s.markers)
    std::printf("%-12d %8d %10.3f  %s\n", m.id, m.observations, m.rms_px,
                m.mapped ? "" : ("NOT MAPPED: " + m.why_not).c_str());
  for (const auto& [reason, n] : s.skipped) std::printf("skipped %d: %s\n", n, reason.c_str());
  if (s.size_free_detections > 0)
    std::printf(
        "steep views: %d detections seen more steeply than --max-view-angle, their size "
        "left free (direction and shape used)\n",
        s.size_free_detections);
  for (const auto& w : s.warnings) std::printf("warning: %s\n", w.c_str());
}

// Image folder input: detect with --dictionary, --marker-size(s), --inverted, --response-gamma;
// a camera that gets no response from it is detected with installed's (--install).
Result<DetectionSession> DetectFolder(const RecalibrateArgs& a,
                                      const std::map<std::string, double>& installed) {
  if (a.dictionary.empty() || !a.marker_size)
    return MakeError("an image folder needs --dictionary and --marker-size (> 0)");
  DetectFolderOptions o;
  o.detector.dictionary = a.dictionary;
  o.detector.inverted = a.inverted;
  if (auto s = ApplyOfflineDetectorFlags(a.detector, &o.detector); !s.ok()) return s.error();
  o.marker_size = *a.marker_size;
  auto sizes = ParseMarkerSizes(a.marker_sizes);
  if (!sizes.ok()) return sizes.error();
  o.marker_sizes = *sizes;
  if (auto s = ParseResponseGamma(a.response_gamma, &o); !s.ok()) return s.error();
  o.installed_response_gamma = installed;
  o.threads = a.mapper.geometry_threads;  // per-frame work, as the mapper's
  std::vector<ResponseEstimateSummary> estimates;
  std::vector<std::string> kept;
  auto session = DetectImageFolder(a.input, o, &estimates, &kept);
  if (!session.ok()) return session;
  PrintResponseEstimates(*session, estimates);
  for (const std::string& id : kept)
    std::printf("%s\n", KeptResponseLine(id, installed.at(id), "").c_str());
  return session;
}

// Detections file input: the detection flags either apply (sizes override the file's) or are
// refused; none is silently ignored. A camera whose header states no response takes installed's
// (--install) into the calibration, though its corners were made linear: said per camera.
Result<DetectionSession> ReadDetectionsInput(const RecalibrateArgs& a,
                                             const std::map<std::string, double>& installed,
                                             DetectionsReadSummary* rs) {
  if (a.inverted)
    return MakeError("--inverted applies to an image folder; '" + a.input +
                     "' holds detections already made");
  if (a.detector.Any())
    return MakeError(
        "--[no-]rescue..., --[no-]model-fit and --[no-]model-psf-... apply to an "
        "image folder; '" +
        a.input +
        "' holds detections already made (their corners are made: run `mctrack "
        "detect` on the images with the flag instead)");
  if (!a.response_gamma.empty())
    return MakeError("--response-gamma applies to an image folder; '" + a.input +
                     "' holds detections already made (its header says what response each "
                     "camera's were made with: cameras[].response_gamma)");
  auto sizes = ParseMarkerSizes(a.marker_sizes);
  if (!sizes.ok()) return sizes.error();
  if (a.marker_size && !(std::isfinite(*a.marker_size) && *a.marker_size > 0.0))
    return MakeError("--marker-size must be > 0 (metres)");
  auto session = ReadDetections(a.input, rs);
  if (!session.ok()) return session;
  const auto dict = DictionaryIdFromName(a.dictionary);
  if (!a.dictionary.empty() && (!dict || DictionaryIdFromName(session->dictionary) != dict))
    return MakeError("--dictionary " + a.dictionary + ": the detections in '" + a.input +
                     "' are of dictionary " + session->dictionary);
  for (const auto& w : rs->warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (rs->skipped_detections > 0)
    std::fprintf(stderr, "warning: %d detections skipped while reading %s\n",
                 rs->skipped_detections, a.input.c_str());
  if (a.marker_size) session->marker_size = *a.marker_size;
  for (const auto& [id, size] : *sizes) session->marker_sizes[id] = size;
  for (const std::string& id : KeepInstalledResponses(installed, &*session))
    std::printf("%s\n", KeptResponseLine(id, installed.at(id), a.input).c_str());
  return session;
}

int WriteOutputs(const RecalibrateArgs& a, const DetectionsReadSummary* read, OutputSet& out,
                 const MapperResult& res, const Certificate& cert,
                 const std::optional<MeasuredScaleSummary>& scale);

int Recalibrate(const RecalibrateArgs& a) {
  const std::string cmd = "recalibrate";
  if (a.out.empty() && !a.install.install)
    return Fail(cmd, "give --out DIR (where to write the results) and/or --install");
  // Refused before the work, not after it: an existing --out, a bad config or install target.
  std::optional<Result<std::unique_ptr<OutputSet>>> set;
  if (!a.out.empty()) {
    set.emplace(OutputSet::Begin(a.out, a.overwrite));
    if (!set->ok()) return Fail(cmd, set->error().message);
  }
  std::optional<InstallTarget> target;
  if (a.install.install) {
    auto t = PrepareInstall(a.install);
    if (!t.ok()) return Fail(cmd, t.error().message);
    target = std::move(*t);
  }
  std::optional<MeasuredLength> measured;
  if (!a.measured.empty()) {
    auto m = ParseMeasuredLength(a.measured);
    if (!m.ok()) return Fail(cmd, m.error().message);
    measured = *m;
  }
  YieldToRunningService(a.install.config);
  // The installed cameras' responses, for the cameras this recalibration gives none.
  const auto installed = target && target->installed ? InstalledResponses(*target->installed)
                                                     : std::map<std::string, double>{};
  Result<DetectionSession> session = MakeError("no input");
  DetectionsReadSummary rs;
  const DetectionsReadSummary* read = nullptr;
  if (fs::is_directory(a.input)) {
    session = DetectFolder(a, installed);
  } else {  // a file: ReadDetections refuses FIFOs, devices and oversized files
    session = ReadDetectionsInput(a, installed, &rs);
    if (session.ok()) read = &rs;
  }
  if (!session.ok()) return Fail(cmd, session.error().message);

  // Several objects: listed, or found because some markers do not move rigidly together.
  MultiObjectOptions objects;
  objects.mapper = a.mapper;
  objects.rigidity.geometry_threads = a.mapper.geometry_threads;
  if (!a.objects.empty()) {
    auto list = ParseObjectMarkers(a.objects);
    if (!list.ok()) return Fail(cmd, list.error().message);
    objects.objects = *list;
  }
  std::string note;
  std::optional<mapping::BuiltHypotheses> built;   // the check's hypotheses, mapped from below
  std::optional<std::vector<PairRigidity>> pairs;  // ... and its pairs, grouped from
  if (!a.objects.empty() ||
      (a.group_objects && WantsSeveralObjects(*session, objects, &note, &built, &pairs))) {
    if (!note.empty()) std::printf("%s\n", note.c_str());
    if (!a.measured.empty()) return Fail(cmd, "--measured applies to one object");
    return RecalibrateObjects(a.input, a.out, set ? set->value().get() : nullptr, *session, objects,
                              a.certificate, target ? &*target : nullptr, a.install,
                              pairs ? &*pairs : nullptr);
  }

  MapperOptions mo = a.mapper;
  auto progress = std::make_shared<std::unique_ptr<Progress>>();
  auto stage_name = std::make_shared<std::string>();
  mo.progress = [progress, stage_name](const std::string& stage, double fraction) {
    if (stage != *stage_name) {
      if (*progress) (*progress)->Done();
      *stage_name = stage;
      *progress = std::make_unique<Progress>(stage, 1000);
    }
    (*progress)->Update(static_cast<long>(fraction * 1000));
  };
  std::string why;
  if (!mo.Check(&why)) return Fail(cmd, why);
  mapping::HypothesisSet hypotheses;
  auto result = RunMapper(*session, mo, &hypotheses, built ? &*built : nullptr);
  if (*progress) (*progress)->Done();
  if (!result.ok()) return Fail(cmd, result.error().message);

  // The certificate judges the result; it never changes it.
  auto cert = ComputeCertificate(*session, *result, mo, a.certificate, &hypotheses);
  if (!cert.ok()) return Fail(cmd, cert.error().message);

  // After the certificate, which works on the session's nominal marker sizes (a common scale
  // changes no residual).
  std::optional<MeasuredScaleSummary> scale;
  if (measured) {
    auto sc = ApplyMeasuredScale(*measured, &*result);
    if (!sc.ok()) return Fail(cmd, sc.error().message);
    scale = *sc;
  }

  const bool refused = cert->verdict == Verdict::kFailed && !a.install.accept_failed;
  std::optional<KeptFrame> kept;
  std::string not_kept;  // why the installed frame cannot be kept (outputs written, no install)
  std::vector<std::string> object_lines;
  if (target && !refused) {
    // An installed calibration of several objects (tools/install_calibration.h): the object,
    // unless --object-id names it, takes the id of the installed one it shares markers with,
    // and the installed objects this session did not map are kept.
    MultiObjectResult as_objects;
    as_objects.result = std::move(*result);
    if (target->installed && a.mapper.object_id == MapperOptions{}.object_id)
      object_lines = NameAfterInstalled(*target->installed, &as_objects);
    *result = std::move(as_objects.result);
    auto k = KeepInstalledFrame(*target, *session, *cert, a.install, &*result);
    if (k.ok())
      kept = std::move(*k);
    else
      not_kept = k.error().message;
    if (kept && target->installed) {
      auto objs = KeepInstalledObjects(*target->installed, &result->calibration);
      if (objs.ok())
        object_lines.insert(object_lines.end(), objs->begin(), objs->end());
      else
        not_kept = objs.error().message;
    }
  }
  PrintSummary(result->summary);
  if (set) {
    if (int rc = WriteOutputs(a, read, ***set, *result, *cert, scale); rc != 0) return rc;
  }
  PrintCertificate(*cert);
  if (scale)
    std::printf("  scale from --measured %s: %.6f m estimated -> x%.6f (%+.3f %%)\n",
                scale->measured.text.c_str(), scale->estimated_m, scale->scale,
                100.0 * (scale->scale - 1.0));
  if (!not_kept.empty()) return Fail(cmd, not_kept + "; NOT installed");
  if (kept && target->installed) PrintComparison(*kept, target->tolerances);
  for (const auto& line : object_lines) std::printf("%s\n", line.c_str());
  if (cert->verdict == Verdict::kFailed && (!target || refused)) {
    // The outputs are written; the last stderr line says why they should not be trusted.
    const std::string reason = cert->reasons.empty() ? "" : PrintableText(cert->reasons.front());
    std::fprintf(stderr, "mctrack %s: certificate failed: %s%s\n", cmd.c_str(), reason.c_str(),
                 target ? "; NOT installed (--accept-failed installs it anyway)" : "");
    return kExitCertificateFailed;
  }
  if (target) return InstallAndReload(*target, a.install, *result, kept ? &*kept : nullptr);
  return 0;
}

int WriteOutputs(const RecalibrateArgs& a, const DetectionsReadSummary* read, OutputSet& out,
                 const MapperResult& res, const Certificate& cert,
                 const std::optional<MeasuredScaleSummary>& scale) {
  const std::string cmd = "recalibrate";
  const MapperResult* result = &res;
  if (auto s = WriteCalibration(out.File("calibration.yaml"), result->calibration); !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = WriteTrajectory(out.File("trajectory.csv"), result->trajectory); !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = WriteFileAtomic(out.File("summary.json"),
                               SummaryJson(a.input, read, result->summary, cert, scale));
      !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = out.Commit(); !s.ok()) return Fail(cmd, out.Explain(s.error()));
  std::printf("wrote %s/{calibration.yaml,trajectory.csv,summary.json}%s\n", a.out.c_str(),
              out.backup().empty() ? "" : (" (previous set: " + out.backup() + ")").c_str());
  return 0;
}

}  // namespace

nlohmann::ordered_json CertificateJsonOf(const Certificate& c) { return CertificateJson(c); }
void PrintCertificateOf(const Certificate& c) { PrintCertificate(c); }

nlohmann::ordered_json FitJson(const std::string& input, const MapperSummary& s) {
  nlohmann::ordered_json j;
  j["format"] = "mctrack-recalibration-summary";
  j["version"] = 1;
  j["input"] = input;
  j["frames_total"] = s.frames_total;
  j["frames_posed"] = s.frames_posed;
  j["initial_rms_px"] = s.initial_rms_px;
  j["final_rms_px"] = s.final_rms_px;
  j["iterations"] = s.iterations;
  j["init_seconds"] = s.init_seconds;
  j["solve_seconds"] = s.solve_seconds;
  j["cameras"] = nlohmann::ordered_json::array();
  for (const auto& c : s.cameras)
    j["cameras"].push_back({{"id", c.id},
                            {"mapped", c.mapped},
                            {"observations", c.observations},
                            {"rms_px", c.rms_px},
                            {"why_not", c.why_not}});
  j["markers"] = nlohmann::ordered_json::array();
  for (const auto& m : s.markers)
    j["markers"].push_back({{"id", m.id},
                            {"mapped", m.mapped},
                            {"observations", m.observations},
                            {"rms_px", m.rms_px},
                            {"why_not", m.why_not}});
  j["skipped"] = nlohmann::ordered_json::object();
  for (const auto& [reason, n] : s.skipped) j["skipped"][reason] = n;
  j["size_free_detections"] = s.size_free_detections;
  j["warnings"] = s.warnings;
  return j;
}

void RegisterRecalibrate(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<RecalibrateArgs>();
  CLI::App* sub = app.add_subcommand(
      "recalibrate",
      "Estimate the camera rig (rig_from_camera), the marker object (object_from_marker) and the "
      "object trajectory from one recorded session (MC-Mapper + bundle adjustment). INPUT is a "
      "detections file (.jsonl) or a layout-A image folder (then --dictionary and --marker-size "
      "are required). Writes OUT/calibration.yaml, OUT/trajectory.csv, OUT/summary.json as one "
      "set: "
      "OUT is replaced whole or not at all. An existing OUT is kept unless --overwrite. Every "
      "run judges its result (summary.json 'certificate', printed): verdict ok, suspect or "
      "failed, with reasons and what to record next. --install (with or without --out) puts the "
      "result in place of the calibration that --config names: refused when the certificate "
      "failed (unless --accept-failed); expressed in the installed calibration's rig frame, "
      "aligned on the cameras that did not move (found by consensus within tolerances from the "
      "certificate, printed per camera and marker with what moved); written atomically with "
      "the previous one kept as NAME.prev (`mctrack rollback` restores it); then the running "
      "mctrackd is sent SIGHUP and its status watched until it reports the new calibration id "
      "(docs/maintenance.md). Exit codes: 0 written / installed (ok or suspect), 3 written but "
      "the certificate says failed (and not installed), 4 installed but the service did not "
      "confirm the new calibration, 1 nothing written or installed (bad input, no solution, "
      "installed frame not kept), 2 bad command line.");
  sub->add_option("input", a->input, "Detections file or layout-A folder")->required();
  sub->add_option("--out", a->out, "Output directory (optional with --install)");
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->add_option("--dictionary", a->dictionary,
                  "Dictionary (image folders; with a detections file it must be the file's)");
  sub->add_option("--marker-size", a->marker_size,
                  "Default marker side, metres (image folders; overrides a detections file's)");
  sub->add_option("--marker-sizes", a->marker_sizes,
                  "Per-id sizes, e.g. 17:0.025,18:0.03 (override a detections file's)");
  sub->add_flag("--inverted", a->inverted,
                "Detect inverted (white-on-black) markers (image folders only)");
  AddOfflineDetectorFlags(sub, &a->detector, "Image folders only: ");
  sub->add_option("--response-gamma", a->response_gamma,
                  "Image folders only: the cameras' response, as `mctrack detect "
                  "--response-gamma` (auto, G or G0,G1,...; default linear). Either way the "
                  "response the detections were made with goes into calibration.yaml "
                  "(cameras[].response_gamma), which mctrackd's corner estimator then uses; with "
                  "--install a camera given none keeps the installed calibration's (said per "
                  "camera)");
  MapperOptions& m = a->mapper;
  sub->add_option("--reference-camera", m.reference_camera,
                  "Camera whose frame is the rig frame (default: the first)");
  sub->add_option("--reference-marker", m.reference_marker,
                  "Marker whose frame is the object frame (default: the smallest id)");
  sub->add_flag("--refine-intrinsics", m.refine_intrinsics,
                "Refine focal lengths, principal points and distortion too");
  sub->add_option("--huber", m.huber_px, "Robust loss scale, px")->capture_default_str();
  sub->add_option("--max-view-angle", m.max_view_angle_deg,
                  "Markers seen more steeply than this (deg from face-on) keep their direction "
                  "and shape in the final solve but not their apparent size (left free), where "
                  "enough other views remain: the detector's corners make steep views slightly "
                  "too large, which would move cameras along their line of sight (0: every "
                  "view's size counts; not with --refine-intrinsics)")
      ->capture_default_str();
  sub->add_option("--max-frame-rotation-std", m.max_frame_rotation_std_deg,
                  "A frame set whose rotation its own corners determine worse than this (deg, "
                  "1-sigma at the final corner RMS) is dropped and counted; 0.5 keeps only poses "
                  "known to ~1 deg at 2 sigma (small markers seen by one or two cameras: "
                  "docs/benchmarks.md); 0: keep every frame set")
      ->capture_default_str();
  sub->add_option("--threads", m.num_threads,
                  "Bundle adjustment threads (1 = bit-for-bit reproducible)")
      ->capture_default_str();
  sub->add_option("--geometry-threads", m.geometry_threads,
                  "Threads of the per-frame work around the bundle adjustment (an image folder's "
                  "detection, frame poses, resection, re-checks, the certificate's fits; the "
                  "same result for every count; 0: one "
                  "per core). Beside a running mctrackd (its control socket answers) every "
                  "thread runs at nice 10")
      ->capture_default_str();
  sub->add_option("--seed", m.seed, "Seed of the sampled medoids")->capture_default_str();
  sub->add_option("--object-id", m.object_id, "Id of the object in the output")
      ->capture_default_str();
  sub->add_option("--measured", a->measured,
                  "A length measured on the object, metres, that fixes the scale (printers scale "
                  "sheets by 0.1-0.5 %): A-B:L between the centres of markers A and B, or A:L for "
                  "marker A's printed side, e.g. 3-7:0.1203");
  sub->add_flag("!--no-held-out", a->certificate.held_out,
                "Skip the certificate's held-out check (it re-fits the map and rig once)");
  sub->add_option("--objects", a->objects,
                  "Several rigid objects moving independently, e.g. tool1:0-7,tool2:10-17: one "
                  "calibration with every object (without it, markers that do not move rigidly "
                  "together are grouped into objects automatically)");
  sub->add_flag("!--no-object-grouping", a->group_objects,
                "One object even when its markers do not appear to move rigidly together");
  AddInstallFlags(sub, &a->install, true);
  sub->callback([a, exit_code] { *exit_code = Recalibrate(*a); });
}

}  // namespace mct::tools
