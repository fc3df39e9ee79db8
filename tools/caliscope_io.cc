// caliscope's camera_array.toml, charuco.toml and timestamps.csv (see caliscope_io.h). Every
// number is range-checked before it is cast or used as a size: these files come from elsewhere.
#include "tools/caliscope_io.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <toml++/toml.h>
#include <opencv2/aruco/charuco.hpp>

#include "core/base/input_file.h"
#include "core/markers/dictionary.h"

namespace mct::tools {
namespace {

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
  for (double v : *size)  // checked before the cast: a double outside int's range is UB
    if (!(v >= 1.0 && v <= 100000.0) || v != std::floor(v))
      return MakeError(Where(path, *t.get("size")) + "'size' must be two integers in [1, 100000]");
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

// TOML allows non-ASCII only inside strings and comments. toml++ 3.3.0 reaches
// __builtin_unreachable (undefined behaviour) on e.g. U+0410 where it looks for whitespace
// (found by fuzz_caliscope), so such a byte is refused before it parses: the line of the first.
int NonAsciiOutsideStrings(std::string_view t) {
  int line = 1;
  for (size_t i = 0; i < t.size(); ++i) {
    const char c = t[i];
    if (c == '\n') ++line;
    if (c == '#') {
      while (i + 1 < t.size() && t[i + 1] != '\n') ++i;
    } else if (c == '"' || c == '\'') {
      const bool multi = t.substr(i, 3) == std::string(3, c);
      const std::string close(multi ? 3 : 1, c);
      for (i += close.size(); i < t.size() && t.substr(i, close.size()) != close; ++i) {
        if (t[i] == '\n') ++line;
        if (c == '"' && t[i] == '\\') ++i;  // an escape: skip the escaped character
      }
      i += close.size() - 1;
    } else if (static_cast<unsigned char>(c) >= 0x80) {
      return line;
    }
  }
  return 0;
}

Result<toml::table> ParseToml(const std::string& name, std::string_view text) {
  if (const int line = NonAsciiOutsideStrings(text); line > 0)
    return MakeError(name + ":" + std::to_string(line) +
                     ": non-ASCII character outside a string or comment");
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    return MakeError(name + ":" + std::to_string(e.source().begin.line) + ": " +
                     std::string(e.description()));
  }
}

// [cameras.<k>]: a decimal k in [0, kMaxCaliscopeCameras).
bool CameraIndex(const std::string& name, int* k) {
  if (name.empty() || name.size() > 9 || name.find_first_not_of("0123456789") != std::string::npos)
    return false;
  const auto r = std::from_chars(name.data(), name.data() + name.size(), *k);
  return r.ec == std::errc() && *k < kMaxCaliscopeCameras;
}

// Board markers from OpenCV's own board: each marker's frame from its objPoints (c0..c3 in
// detection order), x = c0->c1, y = c3->c0, so MarkerCorners() reproduces them.
std::map<int, Rigid3d> BoardFromMarker(const cv::aruco::CharucoBoard& board) {
  std::map<int, Rigid3d> out;
  for (size_t i = 0; i < board.ids.size(); ++i) {
    std::array<Eigen::Vector3d, 4> c;
    for (int k = 0; k < 4; ++k) {
      const cv::Point3f& p = board.objPoints[i][k];
      c[k] = Eigen::Vector3d(p.x, p.y, p.z);
    }
    Eigen::Matrix3d R;
    R.col(0) = (c[1] - c[0]).normalized();
    R.col(1) = (c[0] - c[3]).normalized();
    R.col(2) = R.col(0).cross(R.col(1));
    out[board.ids[i]] = Rigid3d::FromMatrix(R, (c[0] + c[1] + c[2] + c[3]) / 4.0);
  }
  return out;
}

}  // namespace

Result<std::map<int, CaliscopeCamera>> ParseCameraArray(const std::string& path,
                                                        std::string_view text) {
  auto parsed = ParseToml(path, text);
  if (!parsed.ok()) return parsed.error();
  const toml::table& root = *parsed;
  const toml::table* cams = root["cameras"].as_table();
  if (!cams || cams->empty()) return MakeError(path + ":1: no [cameras.<k>] tables");
  std::map<int, CaliscopeCamera> out;
  for (const auto& [key, node] : *cams) {
    const std::string name(key.str());
    const toml::table* t = node.as_table();
    int k = 0;
    if (!t || !CameraIndex(name, &k))
      return MakeError(Where(path, node) + "expected [cameras.<number>] with a number below " +
                       std::to_string(kMaxCaliscopeCameras) + ", got '" + name + "'");
    auto c = ParseCamera(path, k, *t);
    if (!c.ok()) return c.error();
    if (!out.emplace(k, std::move(c.value())).second)
      return MakeError(Where(path, node) + "camera " + std::to_string(k) + " listed twice");
  }
  return out;
}

// Object frame = the frame of the marker with the smallest id.
Result<RigidObject> ParseCharucoBoard(const std::string& path, std::string_view text) {
  auto parsed = ParseToml(path, text);
  if (!parsed.ok()) return parsed.error();
  toml::table& t = *parsed;
  auto cols = t["columns"].value<int>(), rows = t["rows"].value<int>();
  auto square_cm = t["square_size_override_cm"].value<double>();
  auto scale = t["aruco_scale"].value<double>();
  auto dict_name = t["dictionary"].value<std::string>();
  if (!cols || !rows || *cols < 2 || *rows < 2 || *cols > kMaxCharucoSquares / *rows)
    return MakeError(path + ":1: needs integer 'columns' and 'rows' >= 2, at most " +
                     std::to_string(kMaxCharucoSquares) + " squares");
  if (!square_cm || !(*square_cm > 0.0 && *square_cm <= 1000.0))
    return MakeError(path +
                     ":1: needs 'square_size_override_cm' in (0, 1000] (the printed square)");
  if (!scale || !(*scale > 0.0 && *scale < 1.0))
    return MakeError(path + ":1: needs 'aruco_scale' in (0, 1)");
  const auto dict_id = DictionaryIdFromName(dict_name.value_or(""));
  if (!dict_id)
    return MakeError(path + ":1: unknown 'dictionary' '" + dict_name.value_or("") + "'");
  const cv::Ptr<cv::aruco::Dictionary> dict = GetDictionary(*dict_id);
  const int markers = *cols * *rows / 2;  // one per white square
  if (markers > dict->bytesList.rows)
    return MakeError(path + ":1: a " + std::to_string(*cols) + "x" + std::to_string(*rows) +
                     " board has " + std::to_string(markers) + " markers, more than the " +
                     std::to_string(dict->bytesList.rows) + " of '" + *dict_name + "'");
  if (*rows % 2 == 0)
    std::fprintf(stderr,
                 "warning: %s: even row count; OpenCV versions differ in the ChArUco "
                 "layout of such boards (4.6 layout used)\n",
                 path.c_str());
  const double square = *square_cm / 100.0;
  const double side = std::round(square * *scale * 1e9) / 1e9;  // 0.0405, not 0.04050000000000001
  auto board = cv::aruco::CharucoBoard::create(*cols, *rows, static_cast<float>(square),
                                               static_cast<float>(side), dict);
  const std::map<int, Rigid3d> board_from_marker = BoardFromMarker(*board);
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

Result<std::vector<SyncRow>> ParseSyncCsv(const std::string& path, std::string_view text) {
  std::istringstream in{std::string(text)};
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

Result<std::map<int, CaliscopeCamera>> ReadCameraArray(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  return ParseCameraArray(path, *text);
}

Result<RigidObject> ReadCharucoBoard(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  return ParseCharucoBoard(path, *text);
}

Result<std::vector<SyncRow>> ReadSyncCsv(const std::string& path) {
  auto text = ReadInputFile(path, kMaxDataFileBytes);
  if (!text.ok()) return text.error();
  return ParseSyncCsv(path, *text);
}

}  // namespace mct::tools
