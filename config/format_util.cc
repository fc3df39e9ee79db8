// Number text and camera field conversion for the config/ readers and writers.
#include "config/format_util.h"

#include <charconv>
#include <cmath>

#include "config/calibration_validate.h"

namespace mct::config_internal {

std::string FormatDouble(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);  // shortest round trip
  std::string s(buf, res.ptr);
  if (s.find('.') == std::string::npos) {
    const size_t e = s.find('e');
    if (e == std::string::npos)
      s += ".0";
    else
      s.insert(e, ".0");
  }
  return s;
}

bool ParseDouble(std::string_view s, double* v) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
  return res.ec == std::errc() && res.ptr == s.data() + s.size();
}

bool ParseInt64(std::string_view s, int64_t* v) {
  if (s.empty()) return false;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
  return res.ec == std::errc() && res.ptr == s.data() + s.size();
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() &&
         (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> SplitCommas(std::string_view line) {
  std::vector<std::string_view> out;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(Trim(line.substr(start)));
      return out;
    }
    out.push_back(Trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

Result<Camera> CameraFromFields(const std::string& id, int64_t width, int64_t height,
                                const std::string& model, const std::vector<double>& K,
                                const std::vector<double>& dist) {
  Camera cam;
  cam.id = id;
  if (id.empty()) return MakeError("empty camera id");
  if (width <= 0 || height <= 0 || width > 1000000 || height > 1000000)
    return MakeError("camera '" + id + "': width and height must be positive");
  cam.width = static_cast<int>(width);
  cam.height = static_cast<int>(height);
  const auto m = CameraModelFromName(model);
  if (!m)
    return MakeError("camera '" + id + "': unknown model '" + model +
                     "' (expected pinhole-radtan or fisheye-equidistant)");
  cam.model = *m;
  if (K.size() != 4)
    return MakeError("camera '" + id + "': K must have 4 numbers [fx, fy, cx, cy]");
  for (double k : K)
    if (!std::isfinite(k)) return MakeError("camera '" + id + "': K has a non-finite value");
  if (!(K[0] > 0.0) || !(K[1] > 0.0))
    return MakeError("camera '" + id + "': K focal lengths fx, fy must be positive");
  const size_t nd = static_cast<size_t>(NumDistortionParams(cam.model));
  if (dist.size() != nd)
    return MakeError("camera '" + id + "': dist must have " + std::to_string(nd) +
                     " coefficients for model " + model + ", got " + std::to_string(dist.size()));
  for (int i = 0; i < 4; ++i) cam.params[i] = K[i];
  for (size_t i = 0; i < nd; ++i) cam.params[4 + i] = dist[i];
  std::string why;
  if (!cam.Check(&why)) return MakeError(why);
  if (why = ValidateCameraIntrinsics(cam, ""); !why.empty())
    return MakeError("camera '" + id + "': " + why);
  return cam;
}

std::vector<double> CameraK(const Camera& camera) {
  return {camera.params[0], camera.params[1], camera.params[2], camera.params[3]};
}

std::vector<double> CameraDist(const Camera& camera) {
  const int nd = NumDistortionParams(camera.model);
  return std::vector<double>(camera.params.begin() + 4, camera.params.begin() + 4 + nd);
}

Result<Rigid3d> RigidFromFields(const std::vector<double>& q, const std::vector<double>& t) {
  if (q.size() != 4) return MakeError("q must have 4 numbers [w, x, y, z]");
  if (t.size() != 3) return MakeError("t must have 3 numbers [x, y, z]");
  for (double v : q)
    if (!std::isfinite(v)) return MakeError("q has a non-finite value");
  for (double v : t)
    if (!std::isfinite(v)) return MakeError("t has a non-finite value");
  Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  const double norm = quat.norm();
  if (std::abs(norm - 1.0) > 1e-3)
    return MakeError("q is not a unit quaternion (norm " + FormatDouble(norm) + ")");
  return Rigid3d(FileQuaternion(quat), Eigen::Vector3d(t[0], t[1], t[2]));
}

Eigen::Quaterniond FileQuaternion(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond out = q;
  if (std::abs(out.norm() - 1.0) > 1e-12) out.normalize();
  if (out.w() < 0.0) out.coeffs() = -out.coeffs();
  return out;
}

}  // namespace mct::config_internal
