// Input layout A: DIR/<k>/calib.xml and DIR/<k>/<n>.png. Camera folders are sorted by their
// number k (the authors' loader used directory order and so mixed up intrinsics; we do not).
#include "config/image_folder.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>

#include "config/atomic_file.h"
#include "config/format_util.h"
#include "config/isolated.h"
#include "core/base/input_file.h"

namespace mct {
namespace fs = std::filesystem;
namespace {

// Non-negative decimal without zero padding ("0", "12"; not "012", "", "1a").
bool ParseIndexName(const std::string& s, int64_t* v) {
  if (s.empty() || s.size() > 15 || (s.size() > 1 && s[0] == '0')) return false;
  if (!std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) return false;
  return config_internal::ParseInt64(s, v);
}

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// OpenCV radtan order k1,k2,p1,p2[,k3[,k4,k5,k6[,s1..s4[,tx,ty]]]]: only the first five are in
// our model, so any further coefficient must be zero.
Status RadTanFromOpenCv(const std::string& path, const std::vector<double>& d, Camera* cam) {
  const size_t n = d.size();
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    return MakeError(path + ": distortion_coefficients has " + std::to_string(n) +
                     " values, expected 4, 5 or 8 (or 4 with camera_model fisheye-equidistant)");
  for (size_t i = 5; i < n; ++i)
    if (d[i] != 0.0)
      return MakeError(path + ": distortion_coefficients[" + std::to_string(i) +
                       "] is non-zero; only k1,k2,p1,p2,k3 are supported (rational/thin-prism "
                       "models are not)");
  for (size_t i = 0; i < std::min<size_t>(n, 5); ++i) cam->params[4 + i] = d[i];
  return OkStatus();
}

// OpenCV reports a parse error as func = "FILE(LINE): what"; keep "LINE: what" of it, and only a
// generic description otherwise (its own messages are assertion text: "isMap() in 'operator[]'").
std::string DescribeCvError(const std::string& path, const cv::Exception& e) {
  if (e.code == cv::Error::StsParseError) {
    const size_t open = e.func.rfind('('), close = e.func.find("): ", open);
    if (open != std::string::npos && close != std::string::npos)
      return path + ":" + e.func.substr(open + 1, close - open - 1) +
             ": malformed calib.xml: " + e.func.substr(close + 3);
  }
  return path + ": malformed calib.xml: not an OpenCV FileStorage file (XML or YAML)";
}

// A numeric matrix node (type_id opencv-matrix with integer rows, cols, a one-channel dt and as
// many finite numbers as rows * cols), checked before OpenCV reads it: its reader asserts.
Status ReadMatrixNode(const std::string& path, const cv::FileStorage& fsx, const char* key,
                      cv::Mat* out) {
  const cv::FileNode n = fsx[key];
  const std::string where = path + ": " + key + ": ";
  if (n.empty() || n.isNone()) return MakeError(where + "missing");
  if (!n.isMap() || !n["rows"].isInt() || !n["cols"].isInt() || !n["dt"].isString() ||
      !n["data"].isSeq())
    return MakeError(where + "must be an opencv-matrix (rows, cols, dt, data)");
  const int rows = static_cast<int>(n["rows"]), cols = static_cast<int>(n["cols"]);
  if (rows < 1 || cols < 1 || rows > 16 || cols > 16)
    return MakeError(where + "has " + std::to_string(rows) + "x" + std::to_string(cols) +
                     " entries, expected at most 16x16");
  if (n["data"].size() != static_cast<size_t>(rows) * static_cast<size_t>(cols))
    return MakeError(where + "data holds " + std::to_string(n["data"].size()) +
                     " values, rows x cols is " + std::to_string(rows * cols));
  for (const cv::FileNode& v : n["data"])
    if (!v.isReal() && !v.isInt()) return MakeError(where + "data holds a non-number");
  try {
    n >> *out;
  } catch (const cv::Exception&) {
    return MakeError(where +
                     "not a readable numeric matrix (dt must be one of u, c, w, s, i, f, d)");
  }
  if (out->channels() != 1 || out->rows != rows || out->cols != cols)
    return MakeError(where + "must be a one-channel matrix");
  out->convertTo(*out, CV_64F);
  for (auto it = out->begin<double>(); it != out->end<double>(); ++it)
    if (!std::isfinite(*it)) return MakeError(where + "holds a value that is not finite");
  return OkStatus();
}

// calib.xml is text (XML or OpenCV's YAML). OpenCV 4.6's parser reads past its buffer on
// runs of NUL bytes (found by fuzz_calib_xml: a SEGV inside FileStorage::Impl::open), so no
// control character but tab, LF and CR reaches it. Returns "LINE: what" or "".
std::string FindControlByte(const std::string& text) {
  int line = 1;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n') ++line;
    if (c < 0x20 && c != '\t' && c != '\n' && c != '\r') {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", c);
      return std::to_string(line) + ": malformed calib.xml: control character " + hex +
             " (a calib.xml is a text file)";
    }
  }
  return {};
}

Result<Camera> ParseCalibXml(const std::string& path, const cv::FileStorage& fsx,
                             const std::string& camera_id) {
  Camera cam;
  cam.id = camera_id;
  const cv::FileNode w = fsx["image_width"], h = fsx["image_height"];
  if (!w.isInt() || !h.isInt())
    return MakeError(path + ": image_width and image_height must be integers");
  const double wd = w.real(), hd = h.real();
  if (!(wd >= 1 && wd <= 1 << 16 && hd >= 1 && hd <= 1 << 16))
    return MakeError(path + ": image_width and image_height must be in 1..65536 px");
  cam.width = static_cast<int>(w);
  cam.height = static_cast<int>(h);
  cv::Mat K, D;
  if (auto st = ReadMatrixNode(path, fsx, "camera_matrix", &K); !st.ok()) {
    if (fsx["camera_matrix"].empty())
      return MakeError(path + ": camera_matrix must be a 3x3 matrix");
    return st.error();
  }
  if (K.rows != 3 || K.cols != 3) return MakeError(path + ": camera_matrix must be a 3x3 matrix");
  const double eps = 1e-12;
  if (std::abs(K.at<double>(0, 1)) > eps || std::abs(K.at<double>(1, 0)) > eps ||
      std::abs(K.at<double>(2, 0)) > eps || std::abs(K.at<double>(2, 1)) > eps ||
      std::abs(K.at<double>(2, 2) - 1.0) > eps)
    return MakeError(path + ": camera_matrix must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew)");
  cam.params[0] = K.at<double>(0, 0);
  cam.params[1] = K.at<double>(1, 1);
  cam.params[2] = K.at<double>(0, 2);
  cam.params[3] = K.at<double>(1, 2);
  if (auto st = ReadMatrixNode(path, fsx, "distortion_coefficients", &D); !st.ok())
    return st.error();
  if (D.rows != 1 && D.cols != 1)
    return MakeError(path + ": distortion_coefficients must be a 1xN or Nx1 matrix");
  std::vector<double> d(D.begin<double>(), D.end<double>());
  std::string model_name = "pinhole-radtan";
  if (!fsx["camera_model"].empty()) {
    if (!fsx["camera_model"].isString()) return MakeError(path + ": camera_model must be a string");
    model_name = static_cast<std::string>(fsx["camera_model"]);
  }
  const auto model = CameraModelFromName(model_name);
  if (!model) return MakeError(path + ": unknown camera_model '" + model_name + "'");
  cam.model = *model;
  if (cam.model == CameraModel::kFisheyeEquidistant) {
    if (d.size() != 4)
      return MakeError(path + ": fisheye-equidistant needs 4 distortion_coefficients, got " +
                       std::to_string(d.size()));
    for (int i = 0; i < 4; ++i) cam.params[4 + i] = d[i];
  } else if (auto st = RadTanFromOpenCv(path, d, &cam); !st.ok()) {
    return st.error();
  }
  std::string why;
  if (!cam.Check(&why)) return MakeError(path + ": " + why);
  return cam;
}

Result<Camera> ParseInProcess(const std::string& path, const std::string& text,
                              const std::string& camera_id) {
  try {
    cv::FileStorage fsx(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    if (!fsx.isOpened()) return MakeError(path + ": cannot open as OpenCV FileStorage");
    return ParseCalibXml(path, fsx, camera_id);
  } catch (const cv::Exception& e) {
    return MakeError(DescribeCvError(path, e));
  } catch (const std::exception&) {  // OpenCV's parsers also throw std::length_error etc.
    return MakeError(path + ": malformed calib.xml (OpenCV FileStorage cannot parse it)");
  }
}

constexpr int kParseTimeoutMs = 5000;  // a calib.xml parses in well under 10 ms

// The child's answer: "E <message>" or "C width height model p0 .. p8" (%.17g: exact doubles).
std::string EncodeParse(const Result<Camera>& r) {
  if (!r.ok()) return "E " + r.error().message;
  std::string s = "C " + std::to_string(r->width) + " " + std::to_string(r->height) + " " +
                  std::to_string(static_cast<int>(r->model));
  char buf[40];
  for (double p : r->params) {
    std::snprintf(buf, sizeof buf, " %.17g", p);
    s += buf;
  }
  return s;
}

Result<Camera> DecodeParse(const std::string& path, const std::string& camera_id,
                           const std::string& reply) {
  if (reply.rfind("E ", 0) == 0) return MakeError(reply.substr(2));
  std::istringstream in(reply);
  std::string tag;
  int model = 0;
  Camera cam;
  cam.id = camera_id;
  in >> tag >> cam.width >> cam.height >> model;
  for (double& p : cam.params) in >> p;
  if (tag != "C" || in.fail())
    return MakeError(path + ": malformed calib.xml (no answer from the parser)");
  cam.model = static_cast<CameraModel>(model);
  return cam;
}

}  // namespace

Result<Camera> ReadCalibXml(const std::string& path, const std::string& camera_id) {
  // Read by us (regular file, size limit), parsed from memory: OpenCV never opens the path.
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return MakeError(text.error().message + " (calib.xml)");
  if (config_internal::Trim(*text).empty()) return MakeError(path + ": empty file");
  if (const std::string bad = FindControlByte(*text); !bad.empty())
    return MakeError(path + ":" + bad);
  // XML only: OpenCV 4.6's YAML FileStorage parser hangs on some malformed input (found by
  // fuzz_calib_xml: a document marker glued to a key, then a key with no value) and threw
  // std::length_error on other input, and JSON is parsed by the same family of code; a calib.xml
  // from OpenCV's writers, ours and the paper's is XML.
  if (const size_t first = text->find_first_not_of(" \t\r\n");
      first == std::string::npos || (*text)[first] != '<')
    return MakeError(path +
                     ": malformed calib.xml: not an XML FileStorage (it must start with "
                     "'<?xml' or '<opencv_storage>'; YAML and JSON FileStorage are not read)");
  // OpenCV's XML parser also crashes on some input (SEGV on a bare "<?xml version="): it runs in
  // a child process, so a hostile file costs an error message, never the tool or a hang.
  auto reply = RunIsolated([&] { return EncodeParse(ParseInProcess(path, *text, camera_id)); },
                           kParseTimeoutMs, path + ": malformed calib.xml");
  if (!reply.ok()) return reply.error();
  return DecodeParse(path, camera_id, *reply);
}

Status WriteCalibXml(const std::string& path, const Camera& camera) {
  std::string why;
  if (!camera.Check(&why)) return MakeError("cannot write '" + path + "': " + why);
  cv::FileStorage fsx(".xml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fsx << "image_width" << camera.width << "image_height" << camera.height;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx(), 0.0, camera.cx(), 0.0, camera.fy(),
                     camera.cy(), 0.0, 0.0, 1.0);
  const std::vector<double> d = config_internal::CameraDist(camera);
  fsx << "camera_matrix" << K << "distortion_coefficients" << cv::Mat(d, true).reshape(1, 1);
  fsx << "camera_model" << std::string(CameraModelName(camera.model));
  return WriteFileAtomic(path, fsx.releaseAndGetString());
}

namespace {

Status ReadTimestamps(const std::string& path, std::map<int64_t, int64_t>* t_ns) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  auto r = ParseTimestampsCsv(path, *text);
  if (!r.ok()) return r.error();
  *t_ns = std::move(r.value());
  return OkStatus();
}

Status ListFrames(const fs::path& dir, std::map<int64_t, std::string>* frames) {
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".png") continue;
    const std::string stem = e.path().stem().string();
    int64_t n = 0;
    if (!ParseIndexName(stem, &n)) {
      if (AllDigits(stem))
        return MakeError(e.path().string() +
                         ": zero-padded frame number; layout A names frames "
                         "<n>.png without padding");
      continue;  // other images (e.g. "preview.png") are not frames
    }
    // A frame that is a FIFO, device or directory is an error, not silently a missing frame.
    if (auto st = CheckInputFile(e.path().string(), kMaxDataFileBytes); !st.ok()) return st;
    (*frames)[n] = e.path().string();
  }
  return OkStatus();
}

}  // namespace

Result<std::map<int64_t, int64_t>> ParseTimestampsCsv(const std::string& path,
                                                      std::string_view text) {
  std::map<int64_t, int64_t> out;
  std::map<int64_t, int64_t>* t_ns = &out;
  std::istringstream in{std::string(text)};
  std::string line;
  int line_no = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view t = config_internal::Trim(line);
    if (t.empty()) continue;
    const std::string loc = path + ":" + std::to_string(line_no) + ": ";
    if (!have_header) {
      if (t != "frame,t_ns") return MakeError(loc + "header must be 'frame,t_ns'");
      have_header = true;
      continue;
    }
    const auto f = config_internal::SplitCommas(t);
    int64_t frame = 0, ns = 0;
    if (f.size() != 2 || !config_internal::ParseInt64(f[0], &frame) ||
        !config_internal::ParseInt64(f[1], &ns))
      return MakeError(loc + "expected two integers 'frame,t_ns', got '" + std::string(t) + "'");
    if (!t_ns->emplace(frame, ns).second)
      return MakeError(loc + "duplicate frame " + std::to_string(frame));
  }
  if (!have_header) return MakeError(path + ":1: empty file, expected header 'frame,t_ns'");
  return out;
}

Result<ImageFolder> ReadImageFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return MakeError(dir + ": not a directory");
  ImageFolder out;
  out.root = dir;
  std::map<int64_t, fs::path> camera_dirs;  // numeric order, whatever the directory order is
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    int64_t k = 0;
    if (!e.is_directory() || !AllDigits(name)) continue;
    if (!ParseIndexName(name, &k))
      return MakeError(e.path().string() + ": camera folder must be numbered without zero padding");
    camera_dirs[k] = e.path();
  }
  if (ec) return MakeError(dir + ": cannot list: " + ec.message());
  if (camera_dirs.empty()) return MakeError(dir + ": no camera folders 0/, 1/, ... (layout A)");
  for (const auto& [k, path] : camera_dirs) {
    ImageFolderCamera cam;
    cam.index = static_cast<int>(k);
    auto c = ReadCalibXml((path / "calib.xml").string(), "cam" + std::to_string(k));
    if (!c.ok()) return c.error();
    cam.camera = std::move(c.value());
    try {
      if (auto st = ListFrames(path, &cam.frames); !st.ok()) return st.error();
    } catch (const fs::filesystem_error& e) {
      return MakeError(path.string() + ": cannot list: " + e.what());
    }
    out.cameras.push_back(std::move(cam));
  }
  std::set<int64_t> all;
  for (const auto& c : out.cameras)
    for (const auto& [n, p] : c.frames) all.insert(n);
  out.frame_numbers.assign(all.begin(), all.end());
  const fs::path ts = fs::path(dir) / "timestamps.csv";
  if (fs::exists(fs::symlink_status(ts, ec)))  // present at all: a dangling link is an error
    if (auto st = ReadTimestamps(ts.string(), &out.t_ns); !st.ok()) return st.error();
  return out;
}

}  // namespace mct
