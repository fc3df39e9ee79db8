// mctrack import caliscope: a caliscope recording (cam_<k>.mp4, timestamps.csv, camera_array.toml,
// charuco.toml) -> layout A (DIR/<k>/calib.xml, DIR/<k>/<sync_index>.png, DIR/timestamps.csv) and
// its own calibration as DIR/caliscope_calibration.yaml (rig frame = cam 0, rig_from_camera_k =
// cam0_from_world * inv(camk_from_world), object frame = marker 0 of the ChArUco board).
// mctrack transfer-error: cross-camera transfer error of a calibration on detections.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <toml++/toml.h>
#include <nlohmann/json.hpp>
#include <opencv2/aruco/charuco.hpp>

#include "capture/imageio/image_io.h"
#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "config/image_folder.h"
#include "config/output_set.h"
#include "core/base/input_file.h"
#include "core/evaluation/transfer.h"
#include "core/markers/dictionary.h"
#include "tools/caliscope_io.h"
#include "tools/common.h"
#include "tools/marker_sheet.h"

namespace fs = std::filesystem;

namespace mct::tools {

void RegisterImport(CLI::App& app, int* exit_code);

namespace {

// Decodes cam_<k>.mp4 and writes <out>/<k>/<sync_index>.png (grayscale). frame_index is the
// frame's position in the video; when the indices do not fit the video but their count does
// (a trimmed video, as in caliscope's test session), the rank among the camera's rows is used.
Status ExportVideo(const std::string& video, int k, const std::vector<SyncRow>& rows,
                   const fs::path& out_dir) {
  auto reader = imageio::VideoReader::Open(video);
  if (!reader.ok()) return reader.error();
  std::vector<cv::Mat> frames;  // grayscale, decoded in the plugin
  for (cv::Mat f;;) {
    auto more = reader->Read(&f, imageio::Pixel::kGray);
    if (!more.ok()) return more.error();
    if (!*more) break;
    frames.push_back(f);  // Read allocates a fresh buffer per frame
  }
  std::vector<SyncRow> mine;
  for (const auto& r : rows)
    if (r.cam == k) mine.push_back(r);
  std::sort(mine.begin(), mine.end(),
            [](const SyncRow& a, const SyncRow& b) { return a.frame_index < b.frame_index; });
  const int64_t n = static_cast<int64_t>(frames.size());
  const bool fits = !mine.empty() && mine.back().frame_index < n;
  if (!fits && static_cast<int64_t>(mine.size()) != n)
    return MakeError(video + ": " + std::to_string(n) + " frames, but timestamps.csv lists " +
                     std::to_string(mine.size()) + " with frame_index up to " +
                     std::to_string(mine.empty() ? -1 : mine.back().frame_index));
  if (!fits)
    std::fprintf(stderr, "import: %s: frame_index %ld..%ld mapped to video positions 0..%ld\n",
                 video.c_str(), static_cast<long>(mine.front().frame_index),
                 static_cast<long>(mine.back().frame_index), static_cast<long>(n - 1));
  for (size_t i = 0; i < mine.size(); ++i) {
    const cv::Mat& gray = frames[fits ? mine[i].frame_index : static_cast<int64_t>(i)];
    const fs::path png = out_dir / (std::to_string(mine[i].sync_index) + ".png");
    if (auto st = imageio::WriteImage(png.string(), gray); !st.ok()) return st;
  }
  std::fprintf(stderr, "import: cam %d: %zu frames written\n", k, mine.size());
  return OkStatus();
}

struct ImportArgs {
  std::string src;
  std::string out;
  bool overwrite = false;
};

int ImportCaliscope(const ImportArgs& a) {
  const std::string cmd = "import caliscope";
  auto set = OutputSet::Begin(a.out, a.overwrite);  // OUT appears whole at the end, or not at all
  if (!set.ok()) return Fail(cmd, set.error().message);
  const auto fail = [&](const std::string& m) { return Fail(cmd, (*set)->Explain(MakeError(m))); };
  const fs::path src(a.src), out((*set)->staging());
  auto cams = ReadCameraArray((src / "camera_array.toml").string());
  if (!cams.ok()) return Fail(cmd, cams.error().message);
  auto board = ReadCharucoBoard((src / "charuco.toml").string());
  if (!board.ok()) return Fail(cmd, board.error().message);
  const std::string ts_path = (src / "timestamps.csv").string();
  auto rows = ReadSyncCsv(ts_path);
  if (!rows.ok()) return Fail(cmd, rows.error().message);
  std::map<int64_t, std::map<int, double>> sets;  // sync_index -> cam -> frame_time
  for (const auto& r : *rows) {
    if (!cams->count(r.cam))
      return Fail(cmd, ts_path + ": cam_id " + std::to_string(r.cam) + " not in camera_array.toml");
    if (!sets[r.sync_index].emplace(r.cam, r.frame_time).second)
      return Fail(cmd, ts_path + ": sync_index " + std::to_string(r.sync_index) + " lists cam_id " +
                           std::to_string(r.cam) + " twice");
  }
  std::error_code ec;
  Calibration cal;
  const Rigid3d cam0_from_world = cams->begin()->second.camera_from_world;
  cal.reference_camera = cams->begin()->second.camera.id;
  for (const auto& [k, c] : *cams) {
    const fs::path dir = out / std::to_string(k);
    fs::create_directories(dir, ec);
    if (ec) return fail("cannot create " + dir.string() + ": " + ec.message());
    if (auto s = WriteCalibXml((dir / "calib.xml").string(), c.camera); !s.ok())
      return fail(s.error().message);
    const std::string video = (src / ("cam_" + std::to_string(k) + ".mp4")).string();
    if (auto s = ExportVideo(video, k, *rows, dir); !s.ok()) return fail(s.error().message);
    CalibratedCamera cc{c.camera, k == cams->begin()->first
                                      ? Rigid3d()
                                      : cam0_from_world * c.camera_from_world.Inverse()};
    cc.rig_from_camera.rotation = CanonicalQuaternion(cc.rig_from_camera.rotation);
    cal.cameras.push_back(cc);
  }
  cal.objects.push_back(*board);
  std::string ts = "frame,t_ns\n";
  for (const auto& [sync, times] : sets) {
    double sum = 0.0;
    for (const auto& [cam, t] : times) sum += t;
    ts +=
        std::to_string(sync) + "," + std::to_string(std::llround(sum / times.size() * 1e9)) + "\n";
  }
  if (auto s = WriteFileAtomic((out / "timestamps.csv").string(), ts); !s.ok())
    return fail(s.error().message);
  if (auto s = WriteCalibration((out / "caliscope_calibration.yaml").string(), cal); !s.ok())
    return fail(s.error().message);
  if (auto s = (*set)->Commit(); !s.ok()) return fail(s.error().message);
  std::printf("imported %zu cameras, %zu frame sets into %s (+ caliscope_calibration.yaml)%s\n",
              cams->size(), sets.size(), a.out.c_str(),
              (*set)->backup().empty() ? "" : (" (previous: " + (*set)->backup() + ")").c_str());
  return 0;
}

struct TransferArgs {
  std::string calibration;
  std::string detections;
  std::string object;
  int min_source_markers = 1;
  double max_source_rms_px = 0.0;
  std::string markers;
  bool json = false;
};

nlohmann::ordered_json StatsJson(const PixelErrorStats& s) {
  return {{"count", s.count},
          {"median_px", s.median_px},
          {"p90_px", s.p90_px},
          {"mean_px", s.mean_px},
          {"max_px", s.max_px}};
}

int TransferError(const TransferArgs& a) {
  const std::string cmd = "transfer-error";
  auto cal = ReadCalibration(a.calibration);
  if (!cal.ok()) return Fail(cmd, cal.error().message);
  auto session = ReadDetections(a.detections);
  if (!session.ok()) return Fail(cmd, session.error().message);
  TransferOptions o;
  o.object_id = a.object;
  o.min_source_markers = a.min_source_markers;
  o.max_source_rms_px = a.max_source_rms_px;
  if (!a.markers.empty()) {             // empty: every marker
    auto ids = ParseIdList(a.markers);  // the one id-list syntax (marker_sheet.h)
    if (!ids.ok()) return Fail(cmd, "--markers: " + ids.error().message);
    o.marker_ids = std::set<int>(ids->begin(), ids->end());
  }
  auto s = CrossCameraTransferError(*cal, *session, o);
  if (!s.ok()) return Fail(cmd, s.error().message);
  if (a.json) {
    nlohmann::ordered_json j{{"median_px", s->median_px},
                             {"p90_px", s->p90_px},
                             {"mean_px", s->mean_px},
                             {"corners", s->corners},
                             {"frame_sets", s->frame_sets},
                             {"transfers", s->transfers},
                             {"source_poses_rejected", s->source_poses_rejected},
                             {"corners_not_projected", s->corners_not_projected},
                             {"detections_ignored", s->detections_ignored},
                             {"source_fit", StatsJson(s->source_fit)},
                             {"pairs", nlohmann::ordered_json::array()}};
    for (const auto& [key, p] : s->per_pair) {
      auto pj = StatsJson(p);
      pj["from"] = key.first;
      pj["to"] = key.second;
      j["pairs"].push_back(pj);
    }
    std::printf("%s\n", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
    return 0;
  }
  std::printf(
      "cross-camera transfer error: median %.3f px, p90 %.3f px, mean %.3f px over %d "
      "corners (%d frame sets, %d transfers)\n",
      s->median_px, s->p90_px, s->mean_px, s->corners, s->frame_sets, s->transfers);
  std::printf("single-camera fit of the source camera: median rms %.3f px\n",
              s->source_fit.median_px);
  for (const auto& [key, p] : s->per_pair)
    std::printf("  %s -> %s: median %.3f px, p90 %.3f px (%d corners)\n", key.first.c_str(),
                key.second.c_str(), p.median_px, p.p90_px, p.count);
  return 0;
}

}  // namespace

void RegisterImport(CLI::App& app, int* exit_code) {
  CLI::App* imp = app.add_subcommand("import", "Convert a recording of another tool to layout A.");
  imp->require_subcommand(1);
  auto ia = std::make_shared<ImportArgs>();
  CLI::App* cs = imp->add_subcommand(
      "caliscope",
      "caliscope recording (cam_<k>.mp4, timestamps.csv, camera_array.toml, charuco.toml) -> "
      "OUT/<k>/calib.xml, OUT/<k>/<sync_index>.png, OUT/timestamps.csv and "
      "OUT/caliscope_calibration.yaml (the recording's own calibration, rig frame = cam 0), as one "
      "set: OUT appears whole or not at all. An existing OUT is kept unless --overwrite.");
  cs->add_option("src", ia->src, "caliscope recording folder")
      ->required()
      ->check(CLI::ExistingDirectory);
  cs->add_option("--out", ia->out, "Output folder (layout A)")->required();
  cs->add_flag(kOverwriteFlag, ia->overwrite, kOverwriteHelp);
  cs->callback([ia, exit_code] { *exit_code = ImportCaliscope(*ia); });

  auto ta = std::make_shared<TransferArgs>();
  CLI::App* tr = app.add_subcommand(
      "transfer-error",
      "Cross-camera transfer error of a calibration on detections: per frame set and ordered "
      "camera pair (a, b), the object posed from a's corners alone, moved into b through the "
      "calibration and projected against b's corners (px).");
  tr->add_option("calibration", ta->calibration, "calibration.yaml")->required();
  tr->add_option("detections", ta->detections, "Detections file (.jsonl)")->required();
  tr->add_option("--object", ta->object, "Object id (default: the first)");
  tr->add_option("--min-source-markers", ta->min_source_markers,
                 "Markers camera a must see to pose the object")
      ->capture_default_str();
  tr->add_option("--max-source-rms", ta->max_source_rms_px,
                 "Skip source poses whose own fit is worse, px (0: no limit)")
      ->capture_default_str();
  tr->add_option("--markers", ta->markers, "Only these marker ids, e.g. 0-9,12 (default: all)");
  tr->add_flag("--json", ta->json, "Print JSON on stdout");
  tr->callback([ta, exit_code] { *exit_code = TransferError(*ta); });
}

}  // namespace mct::tools
