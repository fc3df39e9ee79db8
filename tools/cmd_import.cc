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
#include "tools/common.h"

namespace fs = std::filesystem;

namespace mct::tools {

void RegisterImport(CLI::App& app, int* exit_code);

namespace {

struct CaliscopeCamera {
  Camera camera;
  Rigid3d camera_from_world;
};

std::string Where(const std::string& path, const toml::node& n) {
  return path + ":" + std::to_string(n.source().begin.line) + ": ";
}

// A numeric array of exactly `n` entries (integers accepted).
Result<std::vector<double>> Numbers(const std::string& path, const toml::table& t,
                                    const std::string& key, size_t n) {
  const toml::node* node = t.get(key);
  if (!node) return MakeError(Where(path, t) + "camera table lacks '" + key + "'");
  const toml::array* a = node->as_array();
  if (!a || a->size() != n)
    return MakeError(Where(path, *node) + "'" + key + "' must be an array of " + std::to_string(n) +
                     " numbers");
  std::vector<double> v;
  for (const auto& e : *a) {
    auto x = e.value<double>();
    if (!x || !std::isfinite(*x))
      return MakeError(Where(path, e) + "'" + key + "' holds a non-number");
    v.push_back(*x);
  }
  return v;
}

// Row-major 3x3 from an array of 3 arrays of 3.
Result<Eigen::Matrix3d> Matrix3(const std::string& path, const toml::table& t,
                                const std::string& key) {
  const toml::node* node = t.get(key);
  if (!node) return MakeError(Where(path, t) + "camera table lacks '" + key + "'");
  const toml::array* rows = node->as_array();
  if (!rows || rows->size() != 3)
    return MakeError(Where(path, *node) + "'" + key + "' must be a 3x3 array of arrays");
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    const toml::array* row = (*rows)[r].as_array();
    if (!row || row->size() != 3)
      return MakeError(Where(path, (*rows)[r]) + "'" + key + "' row must have 3 numbers");
    for (int c = 0; c < 3; ++c) {
      auto x = (*row)[c].value<double>();
      if (!x || !std::isfinite(*x))
        return MakeError(Where(path, (*row)[c]) + "'" + key + "' holds a non-number");
      m(r, c) = *x;
    }
  }
  return m;
}

Result<CaliscopeCamera> ParseCamera(const std::string& path, int k, const toml::table& t) {
  auto K = Matrix3(path, t, "matrix");
  if (!K.ok()) return K.error();
  auto d = Numbers(path, t, "distortions", 5);
  if (!d.ok()) return d.error();
  auto size = Numbers(path, t, "size", 2);
  if (!size.ok()) return size.error();
  auto R = Matrix3(path, t, "rotation");
  if (!R.ok()) return R.error();
  auto tr = Numbers(path, t, "translation", 3);
  if (!tr.ok()) return tr.error();
  if (std::abs(R->determinant() - 1.0) > 1e-3 || !R->isUnitary(1e-3))
    return MakeError(Where(path, *t.get("rotation")) + "'rotation' is not a rotation matrix");
  CaliscopeCamera c;
  c.camera.id = "cam" + std::to_string(k);
  c.camera.width = static_cast<int>((*size)[0]);
  c.camera.height = static_cast<int>((*size)[1]);
  c.camera.model = CameraModel::kPinholeRadTan;
  c.camera.params = {(*K)(0, 0), (*K)(1, 1), (*K)(0, 2), (*K)(1, 2), (*d)[0],
                     (*d)[1],    (*d)[2],    (*d)[3],    (*d)[4]};
  std::string why;
  if (!c.camera.Check(&why)) return MakeError(Where(path, t) + why);
  c.camera_from_world = Rigid3d::FromMatrix(*R, Eigen::Vector3d((*tr)[0], (*tr)[1], (*tr)[2]));
  return c;
}

// A TOML file read by us (regular file, size limit: a FIFO would block toml::parse_file).
Result<toml::table> ParseTomlFile(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  try {
    return toml::parse(*text, path);
  } catch (const toml::parse_error& e) {
    return MakeError(path + ":" + std::to_string(e.source().begin.line) + ": " +
                     std::string(e.description()));
  }
}

Result<std::map<int, CaliscopeCamera>> ReadCameraArray(const std::string& path) {
  auto parsed = ParseTomlFile(path);
  if (!parsed.ok()) return parsed.error();
  toml::table& root = *parsed;
  const toml::table* cams = root["cameras"].as_table();
  if (!cams || cams->empty()) return MakeError(path + ":1: no [cameras.<k>] tables");
  std::map<int, CaliscopeCamera> out;
  for (const auto& [key, node] : *cams) {
    const std::string name(key.str());
    const toml::table* t = node.as_table();
    if (!t || name.empty() || name.find_first_not_of("0123456789") != std::string::npos)
      return MakeError(Where(path, node) + "expected [cameras.<number>], got '" + name + "'");
    auto c = ParseCamera(path, std::stoi(name), *t);
    if (!c.ok()) return c.error();
    out.emplace(std::stoi(name), std::move(c.value()));
  }
  return out;
}

// ChArUco layout from OpenCV's own board: each marker's frame from its objPoints (c0..c3 in
// detection order), x = c0->c1, y = c3->c0, so MarkerCorners() reproduces them; object frame =
// the frame of the marker with the smallest id.
Result<RigidObject> ReadCharucoBoard(const std::string& path) {
  auto parsed = ParseTomlFile(path);
  if (!parsed.ok()) return parsed.error();
  toml::table& t = *parsed;
  auto cols = t["columns"].value<int>(), rows = t["rows"].value<int>();
  auto square_cm = t["square_size_override_cm"].value<double>();
  auto scale = t["aruco_scale"].value<double>();
  auto dict_name = t["dictionary"].value<std::string>();
  if (!cols || !rows || *cols < 2 || *rows < 2)
    return MakeError(path + ":1: needs integer 'columns' and 'rows' >= 2");
  if (!square_cm || !(*square_cm > 0.0))
    return MakeError(path + ":1: needs 'square_size_override_cm' > 0 (the printed square)");
  if (!scale || !(*scale > 0.0 && *scale < 1.0))
    return MakeError(path + ":1: needs 'aruco_scale' in (0, 1)");
  const auto dict_id = DictionaryIdFromName(dict_name.value_or(""));
  if (!dict_id)
    return MakeError(path + ":1: unknown 'dictionary' '" + dict_name.value_or("") + "'");
  if (*rows % 2 == 0)
    std::fprintf(stderr,
                 "warning: %s: even row count; OpenCV versions differ in the ChArUco "
                 "layout of such boards (4.6 layout used)\n",
                 path.c_str());
  const double square = *square_cm / 100.0;
  const double side = std::round(square * *scale * 1e9) / 1e9;  // 0.0405, not 0.04050000000000001
  auto board = cv::aruco::CharucoBoard::create(*cols, *rows, static_cast<float>(square),
                                               static_cast<float>(side), GetDictionary(*dict_id));
  std::map<int, Rigid3d> board_from_marker;
  for (size_t i = 0; i < board->ids.size(); ++i) {
    std::array<Eigen::Vector3d, 4> c;
    for (int k = 0; k < 4; ++k) {
      const cv::Point3f& p = board->objPoints[i][k];
      c[k] = Eigen::Vector3d(p.x, p.y, p.z);
    }
    Eigen::Matrix3d R;
    R.col(0) = (c[1] - c[0]).normalized();
    R.col(1) = (c[0] - c[3]).normalized();
    R.col(2) = R.col(0).cross(R.col(1));
    board_from_marker[board->ids[i]] = Rigid3d::FromMatrix(R, (c[0] + c[1] + c[2] + c[3]) / 4.0);
  }
  RigidObject obj;
  obj.id = "charuco";
  obj.reference_marker = board_from_marker.begin()->first;
  const Rigid3d ref_from_board = board_from_marker.begin()->second.Inverse();
  for (const auto& [id, bm] : board_from_marker) {
    MarkerPlacement m;
    m.id = id;
    m.size = side;
    m.object_from_marker = ref_from_board * bm;
    // OpenCV's board is in float: snap to the micrometre so the file reads 0.108, not 0.1080000028.
    for (int k = 0; k < 3; ++k)
      m.object_from_marker.translation[k] =
          std::round(m.object_from_marker.translation[k] * 1e6) / 1e6;
    m.object_from_marker.rotation = CanonicalQuaternion(m.object_from_marker.rotation);
    obj.markers.push_back(m);
  }
  return obj;
}

struct SyncRow {
  int64_t sync_index = 0;
  int cam = 0;
  int64_t frame_index = 0;
  double frame_time = 0.0;
};

Result<std::vector<SyncRow>> ReadSyncCsv(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  std::istringstream in(std::move(text.value()));
  std::string line;
  std::vector<SyncRow> rows;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::string loc = path + ":" + std::to_string(line_no) + ": ";
    if (line_no == 1) {
      if (line != "sync_index,cam_id,frame_index,frame_time")
        return MakeError(loc + "header must be 'sync_index,cam_id,frame_index,frame_time'");
      continue;
    }
    std::istringstream ss(line);
    SyncRow r;
    char c1 = 0, c2 = 0, c3 = 0;
    std::string rest;
    if (!(ss >> r.sync_index >> c1 >> r.cam >> c2 >> r.frame_index >> c3 >> r.frame_time) ||
        c1 != ',' || c2 != ',' || c3 != ',' || (ss >> rest) || r.sync_index < 0 || r.cam < 0 ||
        r.frame_index < 0 || !std::isfinite(r.frame_time))
      return MakeError(loc + "expected 'sync_index,cam_id,frame_index,frame_time', got '" + line +
                       "'");
    rows.push_back(r);
  }
  if (rows.empty()) return MakeError(path + ": no rows");
  return rows;
}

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

// "0-9,12" -> {0..9, 12}
Result<std::set<int>> ParseIdList(const std::string& text) {
  std::set<int> ids;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    int lo = 0, hi = 0;
    char dash = 0;
    std::istringstream is(item);
    std::string rest;
    if (!(is >> lo)) return MakeError("--markers: bad item '" + item + "'");
    hi = lo;
    if (is >> dash && (dash != '-' || !(is >> hi)))
      return MakeError("--markers: bad item '" + item + "'");
    if ((is >> rest) || hi < lo || lo < 0) return MakeError("--markers: bad item '" + item + "'");
    for (int i = lo; i <= hi; ++i) ids.insert(i);
  }
  return ids;
}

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
  auto ids = ParseIdList(a.markers);
  if (!ids.ok()) return Fail(cmd, ids.error().message);
  o.marker_ids = *ids;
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
    std::printf("%s\n", j.dump(2).c_str());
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
