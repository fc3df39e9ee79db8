// mctrack report: accuracy of a recalibration against ground truth (paper Table 1 metrics),
// and/or one self-contained HTML page about a calibration (--html, tools/report_data.h).
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <optional>

#include <nlohmann/json.hpp>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "config/output_set.h"
#include "core/base/input_file.h"
#include "core/evaluation/evaluation.h"
#include "tools/common.h"
#include "tools/report_data.h"

namespace mct::tools {
namespace {

struct ReportArgs {
  std::string result_dir;
  std::string truth_dir;
  bool json = false;
  std::string html;
  std::string session;
  std::string previous;
  bool overwrite = false;
  HtmlReportOptions options;
};

bool IsDirectory(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool Exists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

Result<AccuracySummary> Accuracy(const ReportArgs& a, const Calibration& cal,
                                 const std::vector<TrajectoryRow>& trajectory) {
  auto gc = ReadCalibration(a.truth_dir + "/calibration.yaml");
  if (!gc.ok()) return gc.error();
  auto gt = ReadTrajectory(a.truth_dir + "/trajectory.csv");
  if (!gt.ok()) return gt.error();
  return EvaluateAccuracy(cal, trajectory, *gc, *gt);
}

// Several objects: the estimate's object k alone, with its trajectory rows.
Result<AccuracySummary> ObjectAccuracy(const ReportArgs& a, const Calibration& cal,
                                       const std::vector<TrajectoryRow>& trajectory, size_t k) {
  Calibration one = cal;
  one.objects = {cal.objects[k]};
  std::vector<TrajectoryRow> rows;
  for (const auto& r : trajectory)
    if (r.object == cal.objects[k].id) rows.push_back(r);
  return Accuracy(a, one, rows);
}

void PrintAccuracy(const AccuracySummary& s, bool json) {
  if (json) {
    std::printf("%s\n", AccuracyJson(s).dump(2).c_str());
    return;
  }
  std::printf("cameras %d: translation %.3f mm, rotation %.4f deg (mean, after rigid alignment)\n",
              s.cameras, s.camera_translation_mm, s.camera_rotation_deg);
  std::printf("markers %d: configuration %.3f mm, scale error %.3f %%\n", s.markers,
              s.configuration_mm, s.scale_error * 100.0);
  std::printf(
      "frames %d: object translation %.3f mm (median %.3f), rotation %.4f deg "
      "(median %.4f, max %.3f, %d > 1 deg)\n",
      s.frames, s.object_translation_mm, s.object_translation_median_mm, s.object_rotation_deg,
      s.object_rotation_median_deg, s.object_rotation_max_deg, s.object_rotation_over_1deg);
  std::printf("        without alignment (rig = reference camera): %.3f mm, %.4f deg\n",
              s.object_translation_direct_mm, s.object_rotation_direct_deg);
}

Result<nlohmann::ordered_json> ReadSummary(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  auto j = nlohmann::ordered_json::parse(*text, nullptr, false);
  if (j.is_discarded()) return MakeError(path + ": not valid JSON");
  if (!j.is_object() || j.value("format", "") != "mctrack-recalibration-summary")
    return MakeError(path +
                     ": not a recalibration summary (format must be "
                     "\"mctrack-recalibration-summary\")");
  return j;
}

// --session: a detections file, or a session folder holding detections.jsonl.
Status AddSession(const ReportArgs& a, HtmlReportInputs* in) {
  std::string path = a.session;
  if (IsDirectory(path)) {
    path += "/detections.jsonl";
    if (!Exists(path))
      return MakeError("--session '" + a.session +
                       "': a folder without detections.jsonl (give a detections file or a "
                       "session folder holding one; `mctrack detect` makes one from images)");
  }
  DetectionsReadSummary rs;
  auto session = ReadDetections(path, &rs);
  if (!session.ok()) return session.error();
  if (rs.skipped_detections > 0)
    in->notes.push_back(std::to_string(rs.skipped_detections) + " detections of " + path +
                        " were skipped while reading it (malformed, unknown camera, duplicate)");
  auto r = ComputeResiduals(in->calibration, in->trajectory, *session, a.options.residuals);
  if (!r.ok()) return MakeError("--session '" + path + "': " + r.error().message);
  for (const auto& id : r->cameras_not_calibrated)
    in->notes.push_back("camera " + id + " of the session is not in the calibration: left out");
  in->session_path = path;
  in->residuals = std::move(*r);
  return OkStatus();
}

// --previous DIR|FILE, or else RESULT.prev (the set `recalibrate --overwrite` keeps).
Status AddPrevious(const ReportArgs& a, HtmlReportInputs* in) {
  std::string path = a.previous;
  if (path.empty()) {
    const std::string backup = BackupPath(a.result_dir) + "/calibration.yaml";
    if (!Exists(backup)) return OkStatus();
    path = backup;
    in->notes.push_back("compared with " + backup +
                        ", the calibration that the last --overwrite replaced (--previous "
                        "chooses another)");
  } else if (IsDirectory(path)) {
    path += "/calibration.yaml";
  }
  auto prev = ReadCalibration(path);
  if (!prev.ok()) return MakeError("--previous: " + prev.error().message);
  in->previous_path = path;
  in->comparison = CompareCalibrations(*prev, in->calibration);
  return OkStatus();
}

int Report(const ReportArgs& a) {
  const std::string cmd = "report";
  if (a.truth_dir.empty() && a.html.empty())
    return Fail(cmd,
                "nothing to report: give --truth DIR (errors against ground truth) and/or "
                "--html FILE (a page about the calibration)");
  if (a.html.empty() && (!a.session.empty() || !a.previous.empty() || a.overwrite))
    return Fail(cmd, "--session, --previous and --overwrite apply to --html FILE");
  if (a.json && a.truth_dir.empty()) return Fail(cmd, "--json prints the --truth report");
  std::string why;
  if (!a.options.Check(&why)) return Fail(cmd, why);
  // An existing page is refused before any work, not after it.
  if (!a.html.empty())
    if (auto s = CheckOutputFile(a.html, a.overwrite); !s.ok()) return Fail(cmd, s.error().message);
  HtmlReportInputs in;
  in.calibration_dir = a.result_dir;
  auto ec = ReadCalibration(a.result_dir + "/calibration.yaml");
  if (!ec.ok()) return Fail(cmd, ec.error().message);
  in.calibration = std::move(*ec);
  auto et = ReadTrajectory(a.result_dir + "/trajectory.csv");
  if (!et.ok()) return Fail(cmd, et.error().message);
  in.trajectory = std::move(*et);
  if (!a.truth_dir.empty() && in.calibration.objects.size() > 1) {
    // Several objects: each against the truth object with its marker ids (--json: an array).
    auto all = nlohmann::ordered_json::array();
    for (size_t k = 0; k < in.calibration.objects.size(); ++k) {
      const std::string& id = in.calibration.objects[k].id;
      // add-object's trajectory holds the new object only: the installed ones are not compared.
      if (std::none_of(in.trajectory.begin(), in.trajectory.end(),
                       [&](const TrajectoryRow& r) { return r.object == id; })) {
        if (a.json)
          all.push_back({{"object", id}, {"accuracy", nullptr}, {"note", "no trajectory rows"}});
        else
          std::printf("object %s: no trajectory rows, not compared\n", id.c_str());
        continue;
      }
      auto s = ObjectAccuracy(a, in.calibration, in.trajectory, k);
      if (!s.ok())
        return Fail(cmd, "object " + in.calibration.objects[k].id + ": " + s.error().message);
      if (!in.accuracy) in.accuracy = *s;
      in.object_accuracy.emplace_back(in.calibration.objects[k].id, *s);
      if (a.json) {
        all.push_back({{"object", in.calibration.objects[k].id}, {"accuracy", AccuracyJson(*s)}});
        continue;
      }
      std::printf("object %s:\n", in.calibration.objects[k].id.c_str());
      PrintAccuracy(*s, false);
    }
    if (a.json) std::printf("%s\n", all.dump(2).c_str());
  } else if (!a.truth_dir.empty()) {
    auto s = Accuracy(a, in.calibration, in.trajectory);
    if (!s.ok()) return Fail(cmd, s.error().message);
    PrintAccuracy(*s, a.json);
    in.accuracy = *s;
  }
  if (a.html.empty()) return 0;

  auto summary = ReadSummary(a.result_dir + "/summary.json");
  if (!summary.ok()) return Fail(cmd, summary.error().message);
  in.summary = std::move(*summary);
  if (!a.session.empty())
    if (auto s = AddSession(a, &in); !s.ok()) return Fail(cmd, s.error().message);
  if (auto s = AddPrevious(a, &in); !s.ok()) return Fail(cmd, s.error().message);
  const std::string page = ReportHtml(ReportData(in, a.options));
  std::string backup;
  if (auto s = KeepBackup(a.html, &backup); !s.ok()) return Fail(cmd, s.error().message);
  if (auto s = WriteFileAtomic(a.html, page); !s.ok()) return Fail(cmd, s.error().message);
  for (const auto& n : in.notes) std::fprintf(stderr, "note: %s\n", n.c_str());
  std::fprintf(stderr, "wrote %s (%zu KiB%s%s%s)%s\n", a.html.c_str(), page.size() / 1024,
               in.residuals ? ", residuals" : ", no session: no residuals",
               in.comparison ? ", compared with " : "", in.previous_path.c_str(),
               backup.empty() ? "" : (" (previous page: " + backup + ")").c_str());
  return 0;
}

}  // namespace

void RegisterReport(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand(
      "report",
      "Compare a recalibration (RESULT/calibration.yaml + trajectory.csv) with ground truth "
      "(--truth TRUTH/ in the same formats, e.g. the gt/ folder of `mctrack simulate`): camera, "
      "marker configuration and object pose errors after a rigid alignment, no scale fitted. "
      "And/or --html FILE: one self-contained page (no network needed) with the cameras and "
      "markers in 3D, residuals per camera and over the image, co-visibility (both from "
      "--session), the trajectory, what moved since --previous, and summary.json's fit and "
      "certificate.");
  sub->add_option("result", a->result_dir, "Folder of the recalibration")->required();
  sub->add_option("--truth", a->truth_dir, "Folder of the ground truth");
  sub->add_flag("--json", a->json, "Print the --truth report as JSON");
  sub->add_option("--html", a->html, "Write the report page to this file");
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->add_option("--session", a->session,
                  "Detections (file, or a session folder with detections.jsonl) for residuals "
                  "and co-visibility: the session the calibration was made from");
  sub->add_option("--previous", a->previous,
                  "Previous calibration (folder or calibration.yaml) to show what moved "
                  "(default: RESULT.prev when it exists)");
  sub->callback([a, exit_code] { *exit_code = Report(*a); });
}

}  // namespace mct::tools
