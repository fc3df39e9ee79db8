// The data of `mctrack report --html` (one JSON object embedded in the page) and the page itself.
// What the page shows and where each part comes from: docs/formats.md, "report.html".
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/evaluation/evaluation.h"
#include "core/geometry/calibration.h"
#include "tools/report_compare.h"
#include "tools/report_residuals.h"

namespace mct::tools {

struct HtmlReportOptions {
  ResidualOptions residuals;
  size_t max_trajectory_points = 4000;  // per object; longer trajectories are thinned evenly
  // Changes shown as "moved" (the recalibration bound of the maintenance workflow, issue 11).
  double moved_translation_m = 0.001;
  double moved_rotation_deg = 0.1;
  bool Check(std::string* why) const;
};

struct HtmlReportInputs {
  std::string calibration_dir;
  Calibration calibration;
  std::vector<TrajectoryRow> trajectory;
  nlohmann::ordered_json summary;  // summary.json as read (its `certificate`, if any, shown whole)
  std::string session_path;        // empty: no session
  std::optional<ResidualReport> residuals;
  std::string previous_path;  // empty: no previous calibration
  std::optional<CalibrationComparison> comparison;
  std::optional<AccuracySummary> accuracy;  // --truth (several objects: the first compared)
  // --truth with several objects: each object compared (id, its figures).
  std::vector<std::pair<std::string, AccuracySummary>> object_accuracy;
  std::vector<std::string> notes;  // said on the page (and by the command on stderr)
};

nlohmann::ordered_json ReportData(const HtmlReportInputs& in, const HtmlReportOptions& options);
// The self-contained page: the compiled-in template (tools/report/) with `data` embedded.
std::string ReportHtml(const nlohmann::ordered_json& data);

// JSON of parts, shared with `report --json`.
nlohmann::ordered_json AccuracyJson(const AccuracySummary& s);

}  // namespace mct::tools
