// Streaming reader of detections JSON Lines (format mctrack-detections v1, docs/formats.md): the
// file is read with std::getline and each line parsed on its own, so memory is one line's DOM.
#include <cmath>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "config/detections_fast.h"
#include "config/detections_io.h"
#include "config/format_util.h"
#include "core/base/input_file.h"
#include "core/markers/dictionary.h"

namespace mct {
namespace {

using json = nlohmann::json;
constexpr int kMaxKeptWarnings = 20;

// Python's json module writes NaN / Infinity literals, which JSON does not allow. Replace them
// (outside strings) by null so that such corners are skipped as non-numeric instead of failing.
bool ReplaceNonFiniteLiterals(const std::string& in, std::string* out) {
  static const char* kTokens[] = {"-Infinity", "Infinity", "-NaN", "NaN"};
  out->clear();
  bool in_string = false, replaced = false;
  for (size_t i = 0; i < in.size(); ++i) {
    const char c = in[i];
    if (in_string) {
      if (c == '\\' && i + 1 < in.size()) {
        *out += c;
        *out += in[++i];
        continue;
      }
      if (c == '"') in_string = false;
      *out += c;
      continue;
    }
    if (c == '"') in_string = true;
    bool matched = false;
    for (const char* tok : kTokens) {
      const size_t n = std::char_traits<char>::length(tok);
      if (in.compare(i, n, tok) == 0) {
        *out += "null";
        i += n - 1;
        matched = replaced = true;
        break;
      }
    }
    if (!matched) *out += c;
  }
  return replaced;
}

std::string CleanJsonError(const std::string& what) {
  // "[json.exception.parse_error.101] parse error at line 1, column 7: syntax error ..."
  std::string s = what;
  const size_t br = s.find("] ");
  if (br != std::string::npos) s = s.substr(br + 2);
  const size_t at = s.find("at line 1, ");
  if (at != std::string::npos) s.erase(at, 11);
  return "malformed JSON: " + s;
}

// Every json::exception is caught, not only parse_error: a number beyond double's range
// ("1e400") throws out_of_range 406, and that used to end the program.
bool ParseJsonLine(const std::string& line, json* j, std::string* err) {
  try {
    *j = json::parse(line);
    return true;
  } catch (const json::exception& e) {
    std::string fixed;
    if (ReplaceNonFiniteLiterals(line, &fixed)) {
      try {
        *j = json::parse(fixed);
        return true;
      } catch (const json::out_of_range& e2) {  // the number, not the literal, is the error
        *err = CleanJsonError(e2.what());
        return false;
      } catch (const json::exception&) {
      }
    }
    *err = CleanJsonError(e.what());
    return false;
  }
}

bool NumberArray(const json& j, std::vector<double>* out) {
  if (!j.is_array()) return false;
  out->clear();
  for (const auto& v : j) {
    if (!v.is_number()) return false;
    out->push_back(v.get<double>());
  }
  return true;
}

bool GetInt64(const json& j, int64_t* v) {
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    if (u > static_cast<uint64_t>(INT64_MAX)) return false;
    *v = static_cast<int64_t>(u);
    return true;
  }
  if (!j.is_number_integer()) return false;
  *v = j.get<int64_t>();
  return true;
}

class DetectionsReader {
 public:
  DetectionsReader(std::string path, DetectionsReadSummary* summary)
      : path_(std::move(path)), summary_(summary) {}

  Error Fail(const std::string& what) const {
    return MakeError(path_ + ":" + std::to_string(line_no_) + ": " + what);
  }
  void Warn(const std::string& what) {
    ++summary_->warning_count;
    if (static_cast<int>(summary_->warnings.size()) < kMaxKeptWarnings)
      summary_->warnings.push_back(path_ + ":" + std::to_string(line_no_) + ": " + what);
  }

  Status Header(const json& h, DetectionSession* s);
  Status Frame(const json& j, const DetectionSession& s, FrameSet* fs);
  void CameraList(const json& list, const std::string& cam_id, std::vector<MarkerObservation>* out);
  void DropDuplicates(const std::string& cam_id, std::vector<MarkerObservation>* list);
  void SkipUnknownCamera(const std::string& cam_id, size_t n);
  bool FromFastPath(config_internal::RawFrameLine* raw, const DetectionSession& s, FrameSet* fs);
  int line_no_ = 0;

 private:
  std::string path_;
  DetectionsReadSummary* summary_;
  std::unordered_map<std::string, int> camera_index_;
};

Status DetectionsReader::Header(const json& h, DetectionSession* s) {
  if (!h.is_object()) return Fail("header must be a JSON object");
  if (!h.contains("format") || h["format"] != "mctrack-detections")
    return Fail("not a detections file: header \"format\" must be \"mctrack-detections\"");
  int64_t version = 0;
  if (!h.contains("version") || !GetInt64(h["version"], &version) || version != 1)
    return Fail("unsupported \"version\" " +
                (h.contains("version") ? h["version"].dump() : "(missing)") +
                ", this reader supports 1");
  if (!h.contains("dictionary") || !h["dictionary"].is_string())
    return Fail("header \"dictionary\" must be a string, e.g. \"ARUCO_4X4_50\"");
  s->dictionary = h["dictionary"].get<std::string>();
  if (!DictionaryIdFromName(s->dictionary))
    return Fail("unknown dictionary \"" + s->dictionary + "\"");
  if (!h.contains("marker_size") || !h["marker_size"].is_number())
    return Fail("header \"marker_size\" must be a number (m)");
  s->marker_size = h["marker_size"].get<double>();
  if (!std::isfinite(s->marker_size) || !(s->marker_size > 0.0))
    return Fail("header \"marker_size\" must be positive and finite");
  if (h.contains("marker_sizes")) {
    const json& ms = h["marker_sizes"];
    if (!ms.is_object()) return Fail("header \"marker_sizes\" must be an object {\"id\": size}");
    for (const auto& [key, val] : ms.items()) {
      int64_t id = 0;
      if (!config_internal::ParseInt64(key, &id) || id < 0 || id > INT32_MAX)
        return Fail("\"marker_sizes\" key \"" + key + "\" is not a marker id");
      if (!val.is_number() || !std::isfinite(val.get<double>()) || !(val.get<double>() > 0.0))
        return Fail("\"marker_sizes\" entry \"" + key + "\" must be a positive number");
      s->marker_sizes[static_cast<int>(id)] = val.get<double>();
    }
  }
  if (!h.contains("cameras") || !h["cameras"].is_array() || h["cameras"].empty())
    return Fail("header \"cameras\" must be a non-empty list");
  for (size_t i = 0; i < h["cameras"].size(); ++i) {
    const json& c = h["cameras"][i];
    const std::string where = "cameras[" + std::to_string(i) + "]: ";
    if (!c.is_object()) return Fail(where + "must be an object");
    if (!c.contains("id") || !c["id"].is_string()) return Fail(where + "\"id\" must be a string");
    int64_t w = 0, hh = 0;
    if (!c.contains("width") || !GetInt64(c["width"], &w) || !c.contains("height") ||
        !GetInt64(c["height"], &hh))
      return Fail(where + "\"width\" and \"height\" must be integers");
    if (!c.contains("model") || !c["model"].is_string())
      return Fail(where + "\"model\" must be a string");
    std::vector<double> K, dist;
    if (!c.contains("K") || !NumberArray(c["K"], &K))
      return Fail(where + "\"K\" must be a list of numbers [fx, fy, cx, cy]");
    if (!c.contains("dist") || !NumberArray(c["dist"], &dist))
      return Fail(where + "\"dist\" must be a list of numbers");
    auto cam = config_internal::CameraFromFields(c["id"].get<std::string>(), w, hh,
                                                 c["model"].get<std::string>(), K, dist);
    if (!cam.ok()) return Fail(where + cam.error().message);
    if (!camera_index_.emplace(cam->id, static_cast<int>(i)).second)
      return Fail(where + "duplicate camera id '" + cam->id + "'");
    s->cameras.push_back(std::move(cam.value()));
    double gamma = 1.0;
    if (c.contains("response_gamma")) {
      if (!c["response_gamma"].is_number() ||
          !(c["response_gamma"].get<double>() >= 0.2 && c["response_gamma"].get<double>() <= 5.0))
        return Fail(where + "\"response_gamma\" must be a number in [0.2, 5]");
      gamma = c["response_gamma"].get<double>();
    }
    s->response_gamma.push_back(gamma);
  }
  bool linear = true;
  for (double g : s->response_gamma) linear = linear && g == 1.0;
  if (linear) s->response_gamma.clear();  // as written when no camera has a response
  return OkStatus();
}

// One camera's detection list; malformed and duplicated detections are skipped with a warning.
void DetectionsReader::CameraList(const json& list, const std::string& cam_id,
                                  std::vector<MarkerObservation>* out) {
  out->clear();
  out->reserve(list.size());
  for (size_t k = 0; k < list.size(); ++k) {
    const json& d = list[k];
    const std::string where = "cameras." + cam_id + "[" + std::to_string(k) + "]: ";
    int64_t id = -1;
    std::string bad;
    if (!d.is_object() || !d.contains("id") || !GetInt64(d["id"], &id) || id < 0 || id > INT32_MAX)
      bad = "detection needs a non-negative integer \"id\"";
    else if (!d.contains("corners") || !d["corners"].is_array() || d["corners"].size() != 4)
      bad = "marker " + std::to_string(id) + ": \"corners\" must be exactly 4 [x, y] points";
    MarkerObservation obs;
    obs.id = static_cast<int>(id);
    for (int c = 0; bad.empty() && c < 4; ++c) {
      const json& p = d["corners"][c];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number() ||
          !std::isfinite(p[0].get<double>()) || !std::isfinite(p[1].get<double>())) {
        bad = "marker " + std::to_string(id) + ": corner " + std::to_string(c) +
              " is not two finite numbers";
        break;
      }
      obs.corners[c] = Eigen::Vector2d(p[0].get<double>(), p[1].get<double>());
    }
    if (!bad.empty()) {
      ++summary_->skipped_malformed;
      ++summary_->skipped_detections;
      Warn(where + bad + "; detection skipped");
      continue;
    }
    out->push_back(obs);
  }
  DropDuplicates(cam_id, out);
}

// Duplicate ids in one image: we cannot tell which one is right, so drop all copies.
void DetectionsReader::DropDuplicates(const std::string& cam_id,
                                      std::vector<MarkerObservation>* list) {
  if (list->size() < 2) return;
  std::unordered_map<int, int> count;
  for (const auto& o : *list) ++count[o.id];
  if (count.size() == list->size()) return;
  std::vector<MarkerObservation> kept;
  for (const auto& o : *list) {
    if (count[o.id] == 1) {
      kept.push_back(o);
      continue;
    }
    ++summary_->skipped_duplicate;
    ++summary_->skipped_detections;
  }
  for (const auto& [id, n] : count)
    if (n > 1)
      Warn("cameras." + cam_id + ": marker " + std::to_string(id) + " listed " + std::to_string(n) +
           " times; all skipped");
  *list = std::move(kept);
}

void DetectionsReader::SkipUnknownCamera(const std::string& cam_id, size_t n) {
  summary_->skipped_unknown_camera += static_cast<int>(n);
  summary_->skipped_detections += static_cast<int>(n);
  Warn("camera '" + cam_id + "' is not in the header; its " + std::to_string(n) +
       " detections are skipped");
}

// The fast path's result, with the same camera look-up and duplicate rule as the JSON path.
bool DetectionsReader::FromFastPath(config_internal::RawFrameLine* raw, const DetectionSession& s,
                                    FrameSet* fs) {
  for (size_t i = 0; i < raw->cameras.size(); ++i)
    for (size_t k = 0; k < i; ++k)
      if (raw->cameras[i].first == raw->cameras[k].first) return false;  // let JSON decide
  fs->frame = raw->frame;
  fs->t_ns = raw->t_ns;
  fs->cameras.assign(s.cameras.size(), {});
  for (auto& [cam_id, list] : raw->cameras) {
    const auto it = camera_index_.find(cam_id);
    if (it == camera_index_.end()) {
      SkipUnknownCamera(cam_id, list.size());
      continue;
    }
    DropDuplicates(cam_id, &list);
    summary_->detections += static_cast<int>(list.size());
    fs->cameras[it->second] = std::move(list);
  }
  return true;
}

Status DetectionsReader::Frame(const json& j, const DetectionSession& s, FrameSet* fs) {
  if (!j.is_object()) return Fail("frame line must be a JSON object");
  if (!j.contains("frame") || !GetInt64(j["frame"], &fs->frame))
    return Fail("\"frame\" must be an integer");
  if (!j.contains("t_ns") || !GetInt64(j["t_ns"], &fs->t_ns))
    return Fail("\"t_ns\" must be an integer (ns)");
  if (!j.contains("cameras") || !j["cameras"].is_object())
    return Fail("\"cameras\" must be an object {camera id: [detections]}");
  fs->cameras.assign(s.cameras.size(), {});
  for (const auto& [cam_id, list] : j["cameras"].items()) {
    if (!list.is_array()) return Fail("cameras." + cam_id + " must be a list of detections");
    const auto it = camera_index_.find(cam_id);
    if (it == camera_index_.end()) {
      SkipUnknownCamera(cam_id, list.size());
      continue;
    }
    CameraList(list, cam_id, &fs->cameras[it->second]);
    summary_->detections += static_cast<int>(fs->cameras[it->second].size());
  }
  return OkStatus();
}

Status Append(const DetectionsReader& reader, FrameSet fs, DetectionSession* session) {
  if (!session->frames.empty() && fs.frame <= session->frames.back().frame)
    return reader.Fail("frame " + std::to_string(fs.frame) + " does not increase (previous " +
                       std::to_string(session->frames.back().frame) + ")");
  session->frames.push_back(std::move(fs));
  return OkStatus();
}

// The whole reader over any stream; `path` names it in messages.
Result<DetectionSession> ReadDetectionsStream(const std::string& path, std::istream& in,
                                              DetectionsReadSummary* summary) {
  DetectionsReadSummary local;
  if (summary == nullptr) summary = &local;
  *summary = DetectionsReadSummary();
  DetectionsReader reader(path, summary);
  DetectionSession session;
  std::string line, err;
  json j;
  config_internal::RawFrameLine raw;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++reader.line_no_;
    if (config_internal::Trim(line).empty()) continue;  // blank lines (e.g. at the end) are fine
    FrameSet fs;
    if (have_header && config_internal::FastParseFrameLine(line, &raw) &&
        reader.FromFastPath(&raw, session, &fs)) {
      if (auto st = Append(reader, std::move(fs), &session); !st.ok()) return st.error();
      continue;
    }
    if (!ParseJsonLine(line, &j, &err)) return reader.Fail(err);
    if (!have_header) {
      if (auto st = reader.Header(j, &session); !st.ok()) return st.error();
      have_header = true;
      continue;
    }
    if (auto st = reader.Frame(j, session, &fs); !st.ok()) return st.error();
    if (auto st = Append(reader, std::move(fs), &session); !st.ok()) return st.error();
  }
  if (in.bad()) return MakeError(path + ": read error");
  summary->lines = reader.line_no_;
  if (!have_header) return MakeError(path + ":1: empty file, expected a detections header line");
  summary->frames = static_cast<int>(session.frames.size());
  return session;
}

}  // namespace

Result<DetectionSession> ReadDetections(const std::string& path, DetectionsReadSummary* summary) {
  // Streamed, so checked first: a FIFO or device would block or never end.
  if (auto st = CheckInputFile(path, kMaxDataFileBytes); !st.ok()) return st.error();
  std::ifstream in(path);
  if (!in) return MakeError("cannot open '" + path + "'");
  return ReadDetectionsStream(path, in, summary);
}

Result<DetectionSession> ParseDetections(const std::string& name, std::string_view text,
                                         DetectionsReadSummary* summary) {
  std::istringstream in{std::string(text)};
  return ReadDetectionsStream(name, in, summary);
}

}  // namespace mct
