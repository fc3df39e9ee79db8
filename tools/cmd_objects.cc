// Several objects (issue 11 item 7): `mctrack recalibrate --objects` (and the automatic grouping
// when markers do not move rigidly together) and `mctrack add-object`. Both write
// OUT/{calibration.yaml,trajectory.csv,summary.json} as one set, like recalibrate.
#include "tools/cmd_objects.h"

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include <nlohmann/json.hpp>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "config/output_set.h"
#include "core/base/printable_text.h"
#include "tools/detect_folder.h"

namespace fs = std::filesystem;

namespace mct::tools {
namespace {

std::string IdList(const std::vector<int>& ids) {
  std::string s;
  for (size_t i = 0; i < ids.size(); ++i) s += (i ? "," : "") + std::to_string(ids[i]);
  return s;
}

// certs: one per entry of r.groups (recalibrate: every object; add-object: the new one).
std::string ObjectsJson(const std::string& input, const MultiObjectResult& r,
                        const std::vector<Certificate>& certs) {
  nlohmann::ordered_json j = FitJson(input, r.result.summary);
  j["objects"] = nlohmann::ordered_json::array();
  size_t worst = 0;
  for (size_t k = 0; k < r.groups.size(); ++k) {
    nlohmann::ordered_json o = {{"id", r.groups[k].id},
                                {"markers", r.groups[k].markers},
                                {"frames_posed", r.objects[k].frames_posed},
                                {"final_rms_px", r.objects[k].final_rms_px}};
    if (k < certs.size()) {
      o["certificate"] = CertificateJsonOf(certs[k]);
      if (certs[k].verdict > certs[worst].verdict) worst = k;
    }
    j["objects"].push_back(o);
  }
  if (certs.empty()) {
    j["certificate"] = {{"verdict", "not computed"}};
  } else {  // the worst object's (its id in "object")
    j["certificate"] = CertificateJsonOf(certs[worst]);
    j["certificate"]["object"] = r.groups[worst].id;
  }
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

void PrintObjects(const MultiObjectResult& r) {
  const MapperSummary& s = r.result.summary;
  std::printf("objects: %zu   frames: %d with a pose of %d   joint RMS: %.3f px (initial %.3f)\n",
              r.groups.size(), s.frames_posed, s.frames_total, s.final_rms_px, s.initial_rms_px);
  std::printf("time: %.2f s per-object mapping, %.2f s joint adjustment (%d iterations)\n",
              s.init_seconds, s.solve_seconds, s.iterations);
  for (size_t k = 0; k < r.groups.size(); ++k)
    std::printf("object %-10s markers %-24s frames posed %d, alone %.3f px\n",
                r.groups[k].id.c_str(), IdList(r.groups[k].markers).c_str(),
                r.objects[k].frames_posed, r.objects[k].final_rms_px);
  for (const auto& c : s.cameras)
    std::printf("%-12s %8d %10.3f  %s\n", c.id.c_str(), c.observations, c.rms_px,
                c.mapped ? "" : ("NOT MAPPED: " + c.why_not).c_str());
  for (const auto& w : s.warnings) std::printf("warning: %s\n", w.c_str());
}

int WriteSet(const std::string& cmd, const std::string& input, const std::string& out_dir,
             OutputSet& out, const MultiObjectResult& r, const std::vector<Certificate>& certs) {
  if (auto s = WriteCalibration(out.File("calibration.yaml"), r.result.calibration); !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = WriteTrajectory(out.File("trajectory.csv"), r.result.trajectory); !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = WriteFileAtomic(out.File("summary.json"), ObjectsJson(input, r, certs)); !s.ok())
    return Fail(cmd, out.Explain(s.error()));
  if (auto s = out.Commit(); !s.ok()) return Fail(cmd, out.Explain(s.error()));
  std::printf("wrote %s/{calibration.yaml,trajectory.csv,summary.json}\n", out_dir.c_str());
  return 0;
}

// The certificate of one object: its own detections under the joint solution (its view), its
// held-out re-fit from the reference camera (noted, not failed, when that camera does not see
// it).
Result<Certificate> JudgeObject(const ObjectView& view, const MapperOptions& mapper,
                                const CertificateOptions& options) {
  MapperOptions mo = mapper;
  mo.object_id = view.result.calibration.objects[0].id;
  mo.reference_marker = view.result.calibration.objects[0].reference_marker;
  mo.reference_camera = view.result.calibration.reference_camera;
  mo.allow_unmapped_cameras = true;
  mo.progress = nullptr;
  return ComputeCertificate(view.session, view.result, mo, options);
}

// The stderr line of a failed certificate (the outputs are written); exit 3.
int CertificateFailed(const std::string& cmd, const std::string& object, const Certificate& c,
                      bool install) {
  const std::string reason = c.reasons.empty() ? "" : PrintableText(c.reasons.front());
  std::fprintf(stderr, "mctrack %s: certificate failed for object %s: %s%s\n", cmd.c_str(),
               PrintableText(object).c_str(), reason.c_str(),
               install ? "; NOT installed (--accept-failed installs it anyway)" : "");
  return kExitCertificateFailed;
}

struct AddObjectArgs {
  std::string input, calibration, out, dictionary, markers;
  double marker_size = 0.0;
  bool overwrite = false;
  AddObjectOptions options;
  InstallArgs install;
};

// The calibration the object is added to: --calibration, or with --install the one installed
// (then --calibration, if given, must be that file: the result replaces it).
Result<Calibration> BaseCalibration(const AddObjectArgs& a, const InstallTarget* target) {
  if (!target) {
    if (a.calibration.empty()) return MakeError("give --calibration INSTALLED or --install");
    return ReadCalibration(a.calibration);
  }
  if (!target->installed)
    return MakeError("--install: nothing is installed at " + target->path +
                     " (add-object adds to an installed calibration)");
  std::error_code ec;
  if (!a.calibration.empty() && !fs::equivalent(a.calibration, target->path, ec))
    return MakeError("--calibration " + a.calibration + " is not the installed " + target->path +
                     " that --install replaces (leave --calibration out)");
  return *target->installed;
}

int AddObject(const AddObjectArgs& a) {
  const std::string cmd = "add-object";
  if (a.out.empty() && !a.install.install)
    return Fail(cmd, "give --out DIR (where to write the results) and/or --install");
  std::unique_ptr<OutputSet> set;
  if (!a.out.empty()) {
    auto s = OutputSet::Begin(a.out, a.overwrite);
    if (!s.ok()) return Fail(cmd, s.error().message);
    set = std::move(*s);
  }
  std::optional<InstallTarget> target;
  if (a.install.install) {
    auto t = PrepareInstall(a.install);
    if (!t.ok()) return Fail(cmd, t.error().message);
    target = std::move(*t);
  }
  auto installed = BaseCalibration(a, target ? &*target : nullptr);
  if (!installed.ok()) return Fail(cmd, installed.error().message);
  AddObjectOptions o = a.options;
  if (!a.markers.empty()) {
    auto ids = ParseObjectMarkers(o.id + ":" + a.markers);  // its own id: one object
    if (!ids.ok()) return Fail(cmd, "--markers: " + ids.error().message);
    o.markers = ids->at(0).markers;
  }
  Result<DetectionSession> session = MakeError("no input");
  if (fs::is_directory(a.input)) {
    if (a.dictionary.empty() || !(a.marker_size > 0.0))
      return Fail(cmd, "an image folder needs --dictionary and --marker-size (> 0)");
    DetectFolderOptions d;
    d.detector.dictionary = a.dictionary;
    d.marker_size = a.marker_size;
    session = DetectImageFolder(a.input, d);
  } else {
    DetectionsReadSummary rs;
    session = ReadDetections(a.input, &rs);
  }
  if (!session.ok()) return Fail(cmd, session.error().message);
  auto r = AddObjectToCalibration(*session, *installed, o);
  if (!r.ok()) return Fail(cmd, r.error().message);
  PrintObjects(*r);
  // Only the new object (the last of the merged calibration; r->groups holds it alone) is
  // judged: the installed ones were judged when they were made.
  const ObjectView view = ViewOfObject(*session, *r, r->result.calibration.objects.size() - 1);
  auto c = JudgeObject(view, o.mapper, CertificateOptions{});
  if (!c.ok()) return Fail(cmd, c.error().message);
  std::printf("object %s ", o.id.c_str());
  PrintCertificateOf(*c);
  if (set)
    if (int rc = WriteSet(cmd, a.input, a.out, *set, *r, {*c}); rc != 0) return rc;
  if (!target) return 0;
  if (c->verdict == Verdict::kFailed && !a.install.accept_failed)
    return CertificateFailed(cmd, o.id, *c, true);
  KeptFrame kept;  // the rig was held fixed: the installed frame, nothing moved
  kept.aligned = true;
  return InstallAndReload(*target, a.install, r->result, &kept, cmd);
}

}  // namespace

bool WantsSeveralObjects(const DetectionSession& session, const MultiObjectOptions& options,
                         std::string* note, std::optional<mapping::BuiltHypotheses>* built,
                         std::optional<std::vector<PairRigidity>>* measured) {
  if (!options.objects.empty()) return true;
  auto hyps =
      mapping::BuildHypotheses(session, options.mapper.tau_e, options.mapper.geometry_threads);
  if (!hyps.ok()) return false;  // the mapper reports the session's problem
  auto pairs = MeasurePairRigidity(session, hyps->set, options.rigidity);
  if (built) *built = std::move(*hyps);
  if (!pairs.ok()) return false;
  if (measured) *measured = *pairs;
  // A loose pair that rigid pairs with more images outweigh (small markers seen together in a
  // few images) is not a second object: the single-object path maps it.
  for (const auto& p : SeparatingLoosePairs(*pairs)) {
    char why[80], buf[240];
    if (p.distance_mad_m > p.tolerance_m)
      std::snprintf(why, sizeof why, "distance varies by %.1f mm", 1e3 * p.distance_mad_m);
    else
      std::snprintf(why, sizeof why, "relative rotation varies by %.1f times its noise",
                    p.rotation_noise_ratio);
    std::snprintf(buf, sizeof buf,
                  "markers %d and %d do not move rigidly together (%s over %d images): mapping "
                  "the rigid groups as separate objects",
                  p.a, p.b, why, p.images);
    *note = buf;
    return true;
  }
  return false;
}

int RecalibrateObjects(const std::string& input, const std::string& out_dir, OutputSet* out,
                       const DetectionSession& session, const MultiObjectOptions& options,
                       const CertificateOptions& certificate, InstallTarget* target,
                       const InstallArgs& install, const std::vector<PairRigidity>* pairs) {
  const std::string cmd = "recalibrate";
  if (target && target->installed && !options.objects.empty()) {
    // A listed marker on an installed object that is not listed: refused before the work.
    Calibration listed;
    for (const ObjectMarkers& o : options.objects) {
      listed.objects.push_back({o.id, -1, {}});
      for (int id : o.markers) listed.objects.back().markers.push_back({id, 0.0, {}});
    }
    if (auto st = KeepInstalledObjects(*target->installed, &listed); !st.ok())
      return Fail(cmd, st.error().message + "; nothing done");
  }
  auto r = RunMultiObjectMapper(session, options, pairs);
  if (!r.ok()) return Fail(cmd, r.error().message);
  std::vector<std::string> names;
  if (target && target->installed && options.objects.empty())
    names = NameAfterInstalled(*target->installed, &*r);
  PrintObjects(*r);
  for (const auto& n : names) std::printf("%s\n", n.c_str());
  std::vector<ObjectView> views;
  std::vector<Certificate> certs;
  int failed = -1;  // the first object whose certificate failed
  for (size_t k = 0; k < r->groups.size(); ++k) {
    views.push_back(ViewOfObject(session, *r, k));
    auto c = JudgeObject(views.back(), options.mapper, certificate);
    if (!c.ok()) return Fail(cmd, "object " + r->groups[k].id + ": " + c.error().message);
    std::printf("object %s ", r->groups[k].id.c_str());
    PrintCertificateOf(*c);
    certs.push_back(*c);
    if (failed < 0 && c->verdict == Verdict::kFailed) failed = static_cast<int>(k);
  }
  // --install: the installed rig frame kept (aligned on the cameras that did not move, with
  // tolerances from every object's certificate), then the installed objects this session did
  // not map kept as they are.
  const bool refused = failed >= 0 && !install.accept_failed;
  std::optional<KeptFrame> kept;
  std::string not_installed;
  std::vector<std::string> kept_objects;
  if (target && !refused) {
    std::vector<JudgedObject> judged;
    for (size_t k = 0; k < views.size(); ++k)
      judged.push_back({&views[k].session, &views[k].result, &certs[k]});
    target->tolerances = TolerancesFromCertificates(judged, install.tolerance);
    if (target->installed) {
      KeepFrameOptions ko;
      ko.align_on = install.align_on;
      ko.new_frame = install.new_frame;
      auto k = KeepFrame(*target->installed, target->tolerances, ko, &r->result);
      if (k.ok()) {
        kept = std::move(*k);
        auto objs = KeepInstalledObjects(*target->installed, &r->result.calibration);
        if (objs.ok())
          kept_objects = *objs;
        else
          not_installed = objs.error().message;
      } else {
        not_installed = k.error().message;
      }
    }
  }
  if (out)
    if (int rc = WriteSet(cmd, input, out_dir, *out, *r, certs); rc != 0) return rc;
  if (!not_installed.empty()) return Fail(cmd, not_installed + "; NOT installed");
  if (kept && target->installed) PrintComparison(*kept, target->tolerances);
  for (const auto& line : kept_objects) std::printf("%s\n", line.c_str());
  if (failed >= 0 && (!target || refused))
    return CertificateFailed(cmd, r->groups[failed].id, certs[failed], target != nullptr);
  if (target) return InstallAndReload(*target, install, r->result, kept ? &*kept : nullptr);
  return 0;
}

void RegisterAddObject(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<AddObjectArgs>();
  CLI::App* sub = app.add_subcommand(
      "add-object",
      "Map a new rigid object from a session with the installed rig held fixed: its cameras "
      "(poses and intrinsics) and objects stay as they are, the new object's markers and its "
      "poses are solved, and OUT/calibration.yaml is the installed calibration with the object "
      "appended (OUT/trajectory.csv: the new object's poses). A marker id already on an "
      "installed object is refused. Install the result with the usual steps (docs/"
      "maintenance.md).");
  sub->add_option("input", a->input, "Detections file or layout-A folder")->required();
  sub->add_option("--calibration", a->calibration,
                  "The installed calibration.yaml (with --install: the one --config names)");
  sub->add_option("--id", a->options.id, "Id of the new object")->required();
  sub->add_option("--markers", a->markers,
                  "Its marker ids, e.g. 20-27 (default: every marker seen that is on no "
                  "installed object)");
  sub->add_option("--out", a->out, "Output directory (optional with --install)");
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->add_option("--dictionary", a->dictionary, "Dictionary (image folders)");
  sub->add_option("--marker-size", a->marker_size, "Marker side, metres (image folders)");
  sub->add_flag("--install", a->install.install,
                "Install the result in place of the calibration that --config names (the rig "
                "is unchanged; the previous one kept as NAME.prev, `mctrack rollback` restores "
                "it), then ask the running mctrackd to reload and wait for the new calibration id");
  sub->add_flag("--accept-failed", a->install.accept_failed,
                "--install even when the new object's certificate says failed");
  AddInstallFlags(sub, &a->install, false);
  sub->callback([a, exit_code] { *exit_code = AddObject(*a); });
}

}  // namespace mct::tools
