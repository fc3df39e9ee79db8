// Writer of detections JSON Lines (format mctrack-detections v1). Numbers are written as the
// shortest decimal that reads back to the same double, so write -> read is bit-exact.
#include <charconv>
#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "config/atomic_file.h"
#include "config/detections_io.h"
#include "config/format_util.h"
#include "core/markers/dictionary.h"

namespace mct {
namespace {

// Camera ids come from other files (a scene, calib.xml folders) and may be any bytes: invalid
// UTF-8 becomes U+FFFD instead of an exception (nlohmann type_error 316).
constexpr auto kReplace = nlohmann::json::error_handler_t::replace;

void AppendNumber(double v, std::string* s) {
  if (!std::isfinite(v)) {  // JSON has no NaN; readers skip a detection with a null corner
    *s += "null";
    return;
  }
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  s->append(buf, res.ptr);
}

std::string CheckSession(const DetectionSession& s) {
  if (!DictionaryIdFromName(s.dictionary)) return "unknown dictionary \"" + s.dictionary + "\"";
  if (!std::isfinite(s.marker_size) || !(s.marker_size > 0.0))
    return "marker_size must be positive and finite";
  for (const auto& [id, size] : s.marker_sizes)
    if (id < 0 || !std::isfinite(size) || !(size > 0.0))
      return "marker_sizes entry " + std::to_string(id) + " is invalid";
  if (s.cameras.empty()) return "no cameras";
  if (!s.response_gamma.empty() && s.response_gamma.size() != s.cameras.size())
    return "response_gamma must have one entry per camera";
  for (double g : s.response_gamma)
    if (!(g >= 0.2 && g <= 5.0)) return "response_gamma must be in [0.2, 5]";
  std::set<std::string> ids;
  for (const auto& c : s.cameras) {
    std::string why;
    if (!c.Check(&why)) return why;
    if (!ids.insert(c.id).second) return "duplicate camera id '" + c.id + "'";
  }
  for (size_t i = 0; i < s.frames.size(); ++i) {
    if (s.frames[i].cameras.size() > s.cameras.size())
      return "frame " + std::to_string(s.frames[i].frame) + " has more camera lists than cameras";
    if (i > 0 && s.frames[i].frame <= s.frames[i - 1].frame)
      return "frame numbers must increase (frame " + std::to_string(s.frames[i].frame) + ")";
  }
  return "";
}

}  // namespace

std::string DetectionsHeaderLine(const DetectionSession& session) {
  nlohmann::ordered_json h;
  h["format"] = "mctrack-detections";
  h["version"] = 1;
  h["dictionary"] = session.dictionary;
  h["marker_size"] = session.marker_size;
  h["marker_sizes"] = nlohmann::ordered_json::object();
  for (const auto& [id, size] : session.marker_sizes) h["marker_sizes"][std::to_string(id)] = size;
  h["cameras"] = nlohmann::ordered_json::array();
  for (size_t i = 0; i < session.cameras.size(); ++i) {
    const Camera& c = session.cameras[i];
    nlohmann::ordered_json cj;
    cj["id"] = c.id;
    cj["width"] = c.width;
    cj["height"] = c.height;
    cj["model"] = std::string(CameraModelName(c.model));
    cj["K"] = config_internal::CameraK(c);
    cj["dist"] = config_internal::CameraDist(c);
    if (i < session.response_gamma.size() && session.response_gamma[i] != 1.0)
      cj["response_gamma"] = session.response_gamma[i];
    h["cameras"].push_back(std::move(cj));
  }
  return h.dump(-1, ' ', false, kReplace);
}

std::string DetectionsFrameLine(const DetectionSession& session, const FrameSet& frame) {
  std::string s;
  s.reserve(64 + 128 * session.cameras.size());
  s += "{\"frame\":" + std::to_string(frame.frame) + ",\"t_ns\":" + std::to_string(frame.t_ns) +
       ",\"cameras\":{";
  for (size_t i = 0; i < session.cameras.size(); ++i) {
    if (i > 0) s += ',';
    s += nlohmann::json(session.cameras[i].id).dump(-1, ' ', false, kReplace);  // escaped
    s += ":[";
    if (i < frame.cameras.size()) {
      const auto& list = frame.cameras[i];
      for (size_t k = 0; k < list.size(); ++k) {
        if (k > 0) s += ',';
        s += "{\"id\":" + std::to_string(list[k].id) + ",\"corners\":[";
        for (int c = 0; c < 4; ++c) {
          s += c > 0 ? ",[" : "[";
          AppendNumber(list[k].corners[c].x(), &s);
          s += ',';
          AppendNumber(list[k].corners[c].y(), &s);
          s += ']';
        }
        s += "]}";
      }
    }
    s += ']';
  }
  s += "}}";
  return s;
}

Status WriteDetections(const std::string& path, const DetectionSession& session) {
  if (const std::string why = CheckSession(session); !why.empty())
    return MakeError("cannot write '" + path + "': " + why);
  std::string out = DetectionsHeaderLine(session) + "\n";
  for (const auto& f : session.frames) {
    out += DetectionsFrameLine(session, f);
    out += '\n';
  }
  return WriteFileAtomic(path, out);
}

}  // namespace mct
