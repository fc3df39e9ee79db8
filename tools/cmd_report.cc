// mctrack report: accuracy of a recalibration against ground truth (paper Table 1 metrics).
#include <cstdio>

#include <nlohmann/json.hpp>

#include "config/calibration_io.h"
#include "core/evaluation/evaluation.h"
#include "tools/common.h"

namespace mct::tools {
namespace {

struct ReportArgs {
  std::string result_dir;
  std::string truth_dir;
  bool json = false;
};

int Report(const ReportArgs& a) {
  const std::string cmd = "report";
  auto ec = ReadCalibration(a.result_dir + "/calibration.yaml");
  if (!ec.ok()) return Fail(cmd, ec.error().message);
  auto et = ReadTrajectory(a.result_dir + "/trajectory.csv");
  if (!et.ok()) return Fail(cmd, et.error().message);
  auto gc = ReadCalibration(a.truth_dir + "/calibration.yaml");
  if (!gc.ok()) return Fail(cmd, gc.error().message);
  auto gt = ReadTrajectory(a.truth_dir + "/trajectory.csv");
  if (!gt.ok()) return Fail(cmd, gt.error().message);
  auto s = EvaluateAccuracy(*ec, *et, *gc, *gt);
  if (!s.ok()) return Fail(cmd, s.error().message);
  if (a.json) {
    nlohmann::ordered_json j{{"cameras", s->cameras},
                             {"camera_translation_mm", s->camera_translation_mm},
                             {"camera_rotation_deg", s->camera_rotation_deg},
                             {"markers", s->markers},
                             {"configuration_mm", s->configuration_mm},
                             {"scale_error", s->scale_error},
                             {"frames", s->frames},
                             {"object_translation_mm", s->object_translation_mm},
                             {"object_rotation_deg", s->object_rotation_deg},
                             {"object_translation_median_mm", s->object_translation_median_mm},
                             {"object_rotation_median_deg", s->object_rotation_median_deg},
                             {"object_rotation_max_deg", s->object_rotation_max_deg},
                             {"object_translation_direct_mm", s->object_translation_direct_mm},
                             {"object_rotation_direct_deg", s->object_rotation_direct_deg}};
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("cameras %d: translation %.3f mm, rotation %.4f deg (mean, after rigid alignment)\n",
              s->cameras, s->camera_translation_mm, s->camera_rotation_deg);
  std::printf("markers %d: configuration %.3f mm, scale error %.3f %%\n", s->markers,
              s->configuration_mm, s->scale_error * 100.0);
  std::printf(
      "frames %d: object translation %.3f mm (median %.3f), rotation %.4f deg "
      "(median %.4f, max %.3f)\n",
      s->frames, s->object_translation_mm, s->object_translation_median_mm, s->object_rotation_deg,
      s->object_rotation_median_deg, s->object_rotation_max_deg);
  std::printf("        without alignment (rig = reference camera): %.3f mm, %.4f deg\n",
              s->object_translation_direct_mm, s->object_rotation_direct_deg);
  return 0;
}

}  // namespace

void RegisterReport(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand(
      "report",
      "Compare a recalibration (RESULT/calibration.yaml + trajectory.csv) with ground truth "
      "(TRUTH/ in the same formats, e.g. the gt/ folder of `mctrack simulate`): camera, marker "
      "configuration and object pose errors after a rigid alignment, no scale fitted.");
  sub->add_option("result", a->result_dir, "Folder of the recalibration")->required();
  sub->add_option("--truth", a->truth_dir, "Folder of the ground truth")->required();
  sub->add_flag("--json", a->json, "Print JSON");
  sub->callback([a, exit_code] { *exit_code = Report(*a); });
}

}  // namespace mct::tools
