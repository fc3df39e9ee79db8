// trajectory.csv: one row per (frame, object) with pose rig_from_object, quaternion [w,x,y,z]
// (written with w >= 0), translation in m, numbers as shortest round-trip decimals.
#include <cmath>
#include <sstream>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/format_util.h"
#include "core/base/input_file.h"

namespace mct {
namespace {

using config_internal::FormatDouble;
constexpr const char* kHeader = "frame,t_ns,object,qw,qx,qy,qz,tx,ty,tz,rms_px,cameras,markers";
constexpr int kNumColumns = 13;
const char* const kColumns[kNumColumns] = {"frame",  "t_ns",    "object", "qw", "qx",
                                           "qy",     "qz",      "tx",     "ty", "tz",
                                           "rms_px", "cameras", "markers"};

std::string ParseRow(const std::vector<std::string_view>& f, TrajectoryRow* row) {
  using config_internal::ParseDouble;
  using config_internal::ParseInt64;
  if (static_cast<int>(f.size()) != kNumColumns)
    return "expected " + std::to_string(kNumColumns) + " columns, got " + std::to_string(f.size());
  auto bad = [&](int col, const char* what) {
    return "column '" + std::string(kColumns[col]) + "': '" + std::string(f[col]) + "' " + what;
  };
  if (!ParseInt64(f[0], &row->frame)) return bad(0, "is not an integer");
  if (!ParseInt64(f[1], &row->t_ns)) return bad(1, "is not an integer");
  if (f[2].empty()) return bad(2, "is empty");
  row->object = std::string(f[2]);
  double v[8];
  for (int i = 0; i < 8; ++i) {
    if (!ParseDouble(f[3 + i], &v[i])) return bad(3 + i, "is not a number");
    if (i < 7 && !std::isfinite(v[i])) return bad(3 + i, "is not finite");
  }
  if (v[7] < 0.0) return bad(10, "is negative");  // rms_px; nan = unknown is allowed
  auto pose = config_internal::RigidFromFields({v[0], v[1], v[2], v[3]}, {v[4], v[5], v[6]});
  if (!pose.ok()) return pose.error().message;
  row->rig_from_object = *pose;
  row->rms_px = v[7];
  int64_t cams = 0, markers = 0;
  if (!ParseInt64(f[11], &cams) || cams < 0 || cams > INT32_MAX)
    return bad(11, "is not a non-negative integer");
  if (!ParseInt64(f[12], &markers) || markers < 0 || markers > INT32_MAX)
    return bad(12, "is not a non-negative integer");
  row->cameras = static_cast<int>(cams);
  row->markers = static_cast<int>(markers);
  return "";
}

}  // namespace

Result<std::vector<TrajectoryRow>> ReadTrajectory(const std::string& path) {
  auto text = ReadInputFile(path, kMaxDataFileBytes);
  if (!text.ok()) return text.error();
  std::istringstream in(std::move(text.value()));
  std::string line;
  int line_no = 0;
  std::vector<TrajectoryRow> rows;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view t = config_internal::Trim(line);
    if (t.empty()) continue;
    if (!have_header) {
      if (t != kHeader)
        return MakeError(path + ":" + std::to_string(line_no) + ": header must be '" + kHeader +
                         "'");
      have_header = true;
      continue;
    }
    TrajectoryRow row;
    if (std::string why = ParseRow(config_internal::SplitCommas(t), &row); !why.empty())
      return MakeError(path + ":" + std::to_string(line_no) + ": row " +
                       std::to_string(rows.size() + 1) + ": " + why);
    rows.push_back(std::move(row));
  }
  if (!have_header) return MakeError(path + ":1: empty file, expected header '" + kHeader + "'");
  return rows;
}

Status WriteTrajectory(const std::string& path, const std::vector<TrajectoryRow>& rows) {
  std::string s = std::string(kHeader) + "\n";
  s.reserve(rows.size() * 200 + s.size());
  for (const auto& r : rows) {
    if (r.object.empty() || r.object.find_first_of(",\"\r\n") != std::string::npos)
      return MakeError("cannot write '" + path + "': object id '" + r.object +
                       "' is empty or has a comma, quote or newline");
    const Eigen::Quaterniond q = config_internal::FileQuaternion(r.rig_from_object.rotation);
    const Eigen::Vector3d& t = r.rig_from_object.translation;
    if (!q.coeffs().allFinite() || !t.allFinite())
      return MakeError("cannot write '" + path + "': non-finite pose in frame " +
                       std::to_string(r.frame));
    s += std::to_string(r.frame) + ',' + std::to_string(r.t_ns) + ',' + r.object;
    for (double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) s += ',' + FormatDouble(v);
    s += ',' + (std::isnan(r.rms_px) ? std::string("nan") : FormatDouble(r.rms_px));
    s += ',' + std::to_string(r.cameras) + ',' + std::to_string(r.markers) + '\n';
  }
  return WriteFileAtomic(path, s);
}

}  // namespace mct
