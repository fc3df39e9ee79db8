// mctrack recalibrate: detections (format B) or a layout-A folder -> calibration.yaml,
// trajectory.csv, summary.json (each written atomically) and a readable summary on stdout.
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "core/mapping/mapper.h"
#include "tools/common.h"
#include "tools/detect_folder.h"

namespace fs = std::filesystem;

namespace mct::tools {
namespace {

struct RecalibrateArgs {
  std::string input;
  std::string out;
  std::string dictionary;
  double marker_size = 0.0;
  std::string marker_sizes;
  bool inverted = false;
  std::string reference_camera;
  int reference_marker = -1;
  bool refine_intrinsics = false;
  double huber_px = 2.0;
  int threads = 1;
  uint64_t seed = 1;
  std::string object_id = "object";
};

std::string SummaryJson(const std::string& input, const MapperSummary& s) {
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
  j["warnings"] = s.warnings;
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
  for (const auto& w : s.warnings) std::printf("warning: %s\n", w.c_str());
}

int Recalibrate(const RecalibrateArgs& a) {
  const std::string cmd = "recalibrate";
  Result<DetectionSession> session = MakeError("no input");
  if (fs::is_directory(a.input)) {
    if (a.dictionary.empty() || !(a.marker_size > 0.0))
      return Fail(cmd, "an image folder needs --dictionary and --marker-size (> 0)");
    DetectFolderOptions o;
    o.detector.dictionary = a.dictionary;
    o.detector.detect_inverted = a.inverted;
    o.marker_size = a.marker_size;
    auto sizes = ParseMarkerSizes(a.marker_sizes);
    if (!sizes.ok()) return Fail(cmd, sizes.error().message);
    o.marker_sizes = *sizes;
    session = DetectImageFolder(a.input, o);
  } else if (fs::is_regular_file(a.input)) {
    DetectionsReadSummary rs;
    session = ReadDetections(a.input, &rs);
    if (session.ok()) {
      for (const auto& w : rs.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
      if (rs.skipped_detections > 0)
        std::fprintf(stderr, "warning: %d detections skipped while reading %s\n",
                     rs.skipped_detections, a.input.c_str());
      if (a.marker_size > 0.0) session->marker_size = a.marker_size;
    }
  } else {
    return Fail(cmd, "input '" + a.input + "' is neither a folder nor a file");
  }
  if (!session.ok()) return Fail(cmd, session.error().message);

  MapperOptions mo;
  mo.reference_camera = a.reference_camera;
  mo.reference_marker = a.reference_marker;
  mo.refine_intrinsics = a.refine_intrinsics;
  mo.huber_px = a.huber_px;
  mo.num_threads = a.threads;
  mo.seed = a.seed;
  mo.object_id = a.object_id;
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
  auto result = RunMapper(*session, mo);
  if (*progress) (*progress)->Done();
  if (!result.ok()) return Fail(cmd, result.error().message);

  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) return Fail(cmd, "cannot create " + a.out + ": " + ec.message());
  const fs::path out(a.out);
  if (auto s = WriteCalibration((out / "calibration.yaml").string(), result->calibration); !s.ok())
    return Fail(cmd, s.error().message);
  if (auto s = WriteTrajectory((out / "trajectory.csv").string(), result->trajectory); !s.ok())
    return Fail(cmd, s.error().message);
  if (auto s =
          WriteFileAtomic((out / "summary.json").string(), SummaryJson(a.input, result->summary));
      !s.ok())
    return Fail(cmd, s.error().message);
  PrintSummary(result->summary);
  std::printf("wrote %s/{calibration.yaml,trajectory.csv,summary.json}\n", a.out.c_str());
  return 0;
}

}  // namespace

void RegisterRecalibrate(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<RecalibrateArgs>();
  CLI::App* sub = app.add_subcommand(
      "recalibrate",
      "Estimate the camera rig (rig_from_camera), the marker object (object_from_marker) and the "
      "object trajectory from one recorded session (MC-Mapper + bundle adjustment). INPUT is a "
      "detections file (.jsonl) or a layout-A image folder (then --dictionary and --marker-size "
      "are required). Writes OUT/calibration.yaml, OUT/trajectory.csv, OUT/summary.json.");
  sub->add_option("input", a->input, "Detections file or layout-A folder")->required();
  sub->add_option("--out", a->out, "Output directory")->required();
  sub->add_option("--dictionary", a->dictionary, "Dictionary (image folder input)");
  sub->add_option("--marker-size", a->marker_size,
                  "Default marker side, metres (image folders; overrides a detections file's)");
  sub->add_option("--marker-sizes", a->marker_sizes, "Per-id sizes, e.g. 17:0.025,18:0.03");
  sub->add_flag("--inverted", a->inverted, "Detect inverted (white-on-black) markers");
  sub->add_option("--reference-camera", a->reference_camera,
                  "Camera whose frame is the rig frame (default: the first)");
  sub->add_option("--reference-marker", a->reference_marker,
                  "Marker whose frame is the object frame (default: the smallest id)");
  sub->add_flag("--refine-intrinsics", a->refine_intrinsics,
                "Refine focal lengths, principal points and distortion too");
  sub->add_option("--huber", a->huber_px, "Robust loss scale, px")->capture_default_str();
  sub->add_option("--threads", a->threads, "Solver threads (1 = bit-for-bit reproducible)")
      ->capture_default_str();
  sub->add_option("--seed", a->seed, "Seed of the sampled medoids")->capture_default_str();
  sub->add_option("--object-id", a->object_id, "Id of the object in the output")
      ->capture_default_str();
  sub->callback([a, exit_code] { *exit_code = Recalibrate(*a); });
}

}  // namespace mct::tools
