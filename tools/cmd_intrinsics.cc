// mctrack intrinsics SESSION --camera ID: one camera's intrinsics from images of a ChArUco board
// in SESSION/<k>/<n>.png (layout A, as mctrack simulate writes it), written as
// SESSION/<k>/calib.xml (or --out) atomically, with RMS, image coverage and a verdict.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>

#include "capture/imageio/image_io.h"
#include "config/image_folder.h"
#include "config/output_set.h"
#include "tools/common.h"
#include "tools/intrinsics_calib.h"

namespace mct::tools {
namespace {

namespace fs = std::filesystem;

struct IntrinsicsArgs {
  std::string session;
  std::string camera;
  std::string board = "charuco:5x7:0.04:0.03:DICT_4X4_50";
  std::string model = "pinhole-radtan";
  std::string out;
  bool overwrite = false;
};

bool Digits(const std::string& s) {
  return !s.empty() && s.size() < 10 && s.find_first_not_of("0123456789") == std::string::npos &&
         (s.size() == 1 || s[0] != '0');
}

// --camera "cam4" or "4" (layout A's ids are cam<k> for folder k) -> SESSION/4.
Result<fs::path> CameraFolder(const std::string& session, const std::string& camera) {
  std::error_code ec;
  if (!fs::is_directory(session, ec)) return MakeError(session + ": not a session folder");
  const std::string k = camera.rfind("cam", 0) == 0 ? camera.substr(3) : camera;
  std::vector<int> folders;
  for (const auto& e : fs::directory_iterator(session, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory() && Digits(name)) folders.push_back(std::stoi(name));
  }
  std::sort(folders.begin(), folders.end());
  if (Digits(k) && std::binary_search(folders.begin(), folders.end(), std::stoi(k)))
    return fs::path(session) / k;
  std::string list;
  for (int f : folders) list += (list.empty() ? "" : ", ") + ("cam" + std::to_string(f));
  return MakeError("unknown camera '" + camera + "': " + session +
                   " has no folder for it (cameras: " + (list.empty() ? "none" : list) +
                   "; --camera takes camK or K for SESSION/K)");
}

Result<std::map<long, std::string>> ListFrames(const fs::path& dir) {
  std::map<long, std::string> frames;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".png" && Digits(e.path().stem().string()))
      frames[std::stol(e.path().stem().string())] = e.path().string();
  if (ec) return MakeError(dir.string() + ": " + ec.message());
  if (frames.empty()) return MakeError(dir.string() + ": no images <n>.png");
  return frames;
}

int Intrinsics(const IntrinsicsArgs& a) {
  const std::string cmd = "intrinsics";
  auto board = ParseCharucoBoardSpec(a.board);
  if (!board.ok()) return Fail(cmd, board.error().message);
  IntrinsicsOptions o;
  if (a.model == "fisheye" || a.model == "fisheye-equidistant")
    o.model = CameraModel::kFisheyeEquidistant;
  else if (a.model != "pinhole-radtan" && a.model != "pinhole")
    return Fail(cmd, "--model '" + a.model + "': expected pinhole-radtan or fisheye");
  auto folder = CameraFolder(a.session, a.camera);
  if (!folder.ok()) return Fail(cmd, folder.error().message);
  const std::string out = a.out.empty() ? (*folder / "calib.xml").string() : a.out;
  if (auto st = CheckOutputFile(out, a.overwrite); !st.ok()) return Fail(cmd, st.error().message);
  auto frames = ListFrames(*folder);
  if (!frames.ok()) return Fail(cmd, frames.error().message);
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  Progress progress("reading " + folder->string(), static_cast<long>(frames->size()));
  for (const auto& [n, path] : *frames) {
    auto img = imageio::ReadImageGray(path);
    if (!img.ok()) return Fail(cmd, img.error().message);
    images.push_back(std::move(img.value()));
    names.push_back(path);
    progress.Update(static_cast<long>(images.size()));
  }
  progress.Done();
  const std::string id = "cam" + folder->filename().string();
  auto r = CalibrateIntrinsics(images, names, *board, o, id);
  if (!r.ok()) return Fail(cmd, folder->string() + ": " + r.error().message);
  std::string backup;
  if (auto st = KeepBackup(out, &backup); !st.ok()) return Fail(cmd, st.error().message);
  if (auto st = WriteCalibXml(out, r->camera); !st.ok()) return Fail(cmd, st.error().message);
  const Camera& c = r->camera;
  std::printf("%s: %s %dx%d from %d of %d images (%d corners, %d dropped as outliers), board %s\n",
              id.c_str(), std::string(CameraModelName(c.model)).c_str(), c.width, c.height,
              r->views_used, r->images, r->corners_used, r->corners_rejected,
              board->ToString().c_str());
  std::printf("fx %.3f fy %.3f cx %.3f cy %.3f px; distortion", c.fx(), c.fy(), c.cx(), c.cy());
  for (int i = 0; i < NumDistortionParams(c.model); ++i) std::printf(" %.6g", c.params[4 + i]);
  std::printf("\nRMS %.3f px, image coverage %.0f %% (%dx%d cells)\n", r->rms_px,
              r->coverage * 100.0, o.coverage_columns, o.coverage_rows);
  std::printf("verdict: %s\n", r->verdict.c_str());
  std::printf("-> %s%s\n", out.c_str(),
              backup.empty() ? "" : (" (previous: " + backup + ")").c_str());
  return 0;
}

}  // namespace

void RegisterIntrinsics(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<IntrinsicsArgs>();
  CLI::App* sub = app.add_subcommand(
      "intrinsics",
      "Calibrate one camera's intrinsics from images of a ChArUco board (SESSION/<k>/<n>.png) "
      "with OpenCV and write them as SESSION/<k>/calib.xml; prints RMS, the image coverage "
      "of the board corners and a verdict (\"good\" or what to record next).");
  sub->add_option("session", a->session, "Session folder (layout A: SESSION/<k>/<n>.png)")
      ->required();
  sub->add_option("--camera", a->camera, "Camera id camK or folder number K")->required();
  sub->add_option("--board", a->board,
                  "charuco:COLSxROWS:SQUARE:MARKER:DICT (squares; lengths in m)")
      ->capture_default_str();
  sub->add_option("--model", a->model, "pinhole-radtan (k1,k2,p1,p2,k3) or fisheye (k1..k4)")
      ->capture_default_str();
  sub->add_option("--out", a->out, "Output calib.xml (default SESSION/<k>/calib.xml)");
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->callback([a, exit_code] { *exit_code = Intrinsics(*a); });
}

}  // namespace mct::tools
