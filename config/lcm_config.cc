// The lcm section's table and value checks (url schemes, channel names), and the reader that
// `mctrack listen --config` uses.
#include "config/lcm_config.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "binder/binder.h"

namespace mct {
namespace {

bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}

// udpm://A.B.C.D:PORT?opts with A.B.C.D multicast (224.0.0.0/4); memq://; file://PATH.
bool CheckLcmUrl(const std::string& url, std::string* why) {
  const std::string bad = "'" + url + "': ";
  if (url.rfind("memq://", 0) == 0) return true;
  if (url.rfind("file://", 0) == 0) {
    if (url.size() == 7 || url[7] == '?') return Fail(why, bad + "file:// needs a path");
    return true;
  }
  if (url.rfind("udpm://", 0) != 0)
    return Fail(why, bad + "unsupported scheme (udpm://, memq://, file://)");
  const std::string hostport = url.substr(7, url.find('?') - 7);
  if (hostport.empty()) return true;  // LCM's default group and port
  int a[4] = {0, 0, 0, 0}, port = 7667;
  char tail = 0;
  const size_t colon = hostport.find(':');
  const std::string host = hostport.substr(0, colon);
  if (std::sscanf(host.c_str(), "%d.%d.%d.%d%c", &a[0], &a[1], &a[2], &a[3], &tail) != 4 ||
      std::any_of(a, a + 4, [](int b) { return b < 0 || b > 255; }) || a[0] < 224 || a[0] > 239)
    return Fail(why, bad + "udpm:// needs an IPv4 multicast group (224.0.0.0 - 239.255.255.255)");
  if (colon != std::string::npos &&
      (std::sscanf(hostport.c_str() + colon + 1, "%d%c", &port, &tail) != 1 || port < 1 ||
       port > 65535))
    return Fail(why, bad + "port must be in 1..65535");
  return true;
}

// The port of a udpm:// URL (LCM's 7667 when it names none); -1 for other schemes.
int UdpmPort(const std::string& url) {
  if (url.rfind("udpm://", 0) != 0) return -1;
  const std::string hostport = url.substr(7, url.find('?') - 7);
  const size_t colon = hostport.find(':');
  return colon == std::string::npos ? 7667 : std::atoi(hostport.c_str() + colon + 1);
}

}  // namespace

bool LcmOptions::Check(std::string* why) const {
  if (std::string w; !CheckLcmUrl(url, &w)) return Fail(why, "url: " + w);
  if (std::string w; !node_detections_url.empty() && !CheckLcmUrl(node_detections_url, &w))
    return Fail(why, "node_detections_url: " + w);
  if (std::string w; !predictions_url.empty() && !CheckLcmUrl(predictions_url, &w))
    return Fail(why, "predictions_url: " + w);
  if (predictions_per_node && PredictionsUrl().rfind("udpm://", 0) != 0)
    return Fail(why, "predictions_per_node: needs a udpm:// predictions_url (or url)");
  if (predictions_per_node) {  // the nodes' ports: base + 1 .. base + kPredictionPorts
    const int base = UdpmPort(PredictionsUrl());
    if (base + kPredictionPorts > 65535)
      return Fail(why, "predictions_per_node: the predictions port + " +
                           std::to_string(kPredictionPorts) + " must be <= 65535");
    // LCM binds INADDR_ANY:port: a node's port equal to another URL's would take its traffic.
    for (const std::string* other : {&url, &NodeDetectionsUrl()})
      if (const int p = UdpmPort(*other); p > base && p <= base + kPredictionPorts)
        return Fail(why, "predictions_per_node: the detection nodes' predictions use ports " +
                             std::to_string(base + 1) + ".." +
                             std::to_string(base + kPredictionPorts) + ", which include " +
                             std::to_string(p) + " of '" + *other +
                             "': give predictions_url a port outside them");
  }
  if (pose_channel_prefix.empty()) return Fail(why, "pose_channel_prefix: empty");
  if (detections_channel_prefix.empty()) return Fail(why, "detections_channel_prefix: empty");
  if (status_channel.empty() || status_channel.size() > kMaxLcmChannel)
    return Fail(why, "status_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  if (sync_channel.empty() || sync_channel.size() > kMaxLcmChannel)
    return Fail(why, "sync_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  if (camera_health_channel.empty() || camera_health_channel.size() > kMaxLcmChannel)
    return Fail(why,
                "camera_health_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  // Subscribed to as prefix + ".*", a regular expression: plain characters only.
  if (node_detections_channel_prefix.empty() ||
      node_detections_channel_prefix.find_first_not_of(
          "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-/") != std::string::npos)
    return Fail(why, "node_detections_channel_prefix: letters, digits, _ - / only");
  if (predictions_channel_prefix.empty() ||
      predictions_channel_prefix.find_first_not_of(
          "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-/") != std::string::npos)
    return Fail(why, "predictions_channel_prefix: letters, digits, _ - / only");
  if (node_status_channel.empty() || node_status_channel.size() > kMaxLcmChannel)
    return Fail(why,
                "node_status_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  if (node_clock_channel.empty() || node_clock_channel.size() > kMaxLcmChannel)
    return Fail(why,
                "node_clock_channel: must have 1.." + std::to_string(kMaxLcmChannel) + " chars");
  return true;
}

Status BindLcmOptions(const bind::Binder& b, const YAML::Node& n, const std::string& key,
                      LcmOptions* o) {
  auto st = b.Map(
      n, key,
      {b.String("url", &o->url), b.String("pose_channel_prefix", &o->pose_channel_prefix),
       b.String("detections_channel_prefix", &o->detections_channel_prefix),
       b.String("status_channel", &o->status_channel), b.String("sync_channel", &o->sync_channel),
       b.String("camera_health_channel", &o->camera_health_channel),
       b.Boolean("publish_detections", &o->publish_detections),
       b.String("node_detections_channel_prefix", &o->node_detections_channel_prefix),
       b.String("node_status_channel", &o->node_status_channel),
       b.String("node_clock_channel", &o->node_clock_channel),
       b.String("predictions_channel_prefix", &o->predictions_channel_prefix),
       b.String("node_detections_url", &o->node_detections_url),
       b.String("predictions_url", &o->predictions_url),
       b.Boolean("predictions_per_node", &o->predictions_per_node)});
  if (!st.ok()) return st;
  if (std::string why; !o->Check(&why)) {  // why = "field: what"
    const size_t colon = why.find(": ");
    const std::string field = why.substr(0, colon);
    const YAML::Node at = n[field];
    return b.Fail(at ? at : n, bind::Binder::Join(key, field), why.substr(colon + 2));
  }
  return OkStatus();
}

std::string LcmOptions::NodePredictionsUrl(const std::string& node_id) const {
  const std::string& base = PredictionsUrl();
  if (!predictions_per_node) return base;
  // udpm://GROUP[:PORT][?opts] (checked by Check): the port replaced, the rest kept.
  const size_t q = std::min(base.find('?'), base.size());
  const std::string hostport = base.substr(7, q - 7);
  const size_t colon = hostport.find(':');
  const int port = UdpmPort(base);
  // FNV-1a: stable across hosts, builds and versions (std::hash is not).
  uint32_t h = 2166136261u;
  for (const char c : node_id) h = (h ^ static_cast<unsigned char>(c)) * 16777619u;
  const std::string group =
      hostport.empty() ? "239.255.76.67" : hostport.substr(0, std::min(colon, hostport.size()));
  return "udpm://" + group + ":" + std::to_string(port + 1 + h % kPredictionPorts) + base.substr(q);
}

std::string UdpmWithRecvBuf(const std::string& url, int bytes) {
  if (url.rfind("udpm://", 0) != 0 || url.find("recv_buf_size=") != std::string::npos) return url;
  return url + (url.find('?') == std::string::npos ? "?" : "&") +
         "recv_buf_size=" + std::to_string(bytes);
}

Status BindIdList(const bind::Binder& b, const YAML::Node& n, const std::string& key,
                  std::vector<std::string>* ids) {
  ids->clear();
  return b.List(n, key, 0, [&](const YAML::Node& e, const std::string& k, size_t) -> Status {
    std::string id;
    if (auto st = b.GetString(e, k, &id); !st.ok()) return st;
    ids->push_back(id);
    return OkStatus();
  });
}

Result<LcmListenConfig> ReadLcmSection(const std::string& path) {
  auto b = bind::Binder::Load(path);
  if (!b.ok()) return b.error();
  const YAML::Node& root = b->root();
  if (!root.IsMap()) return b->Fail(root, "", "not a mctrackd config (expected a mapping)");
  LcmListenConfig c;
  if (const YAML::Node l = root["lcm"])
    if (auto st = BindLcmOptions(*b, l, "lcm", &c.lcm); !st.ok()) return st.error();
  if (const YAML::Node ob = root["objects"])
    if (auto st = BindIdList(*b, ob, "objects", &c.objects); !st.ok()) return st.error();
  if (const YAML::Node cams = root["cameras"]; cams && cams.IsSequence())
    for (size_t i = 0; i < cams.size(); ++i)
      if (cams[i].IsMap() && cams[i]["id"]) {
        std::string id;
        const std::string key = "cameras[" + std::to_string(i) + "].id";
        if (auto st = b->GetString(cams[i]["id"], key, &id); !st.ok()) return st.error();
        c.camera_ids.push_back(id);
      }
  if (const YAML::Node cal = root["calibration"]) {
    if (auto st = b->GetString(cal, "calibration", &c.calibration_path); !st.ok())
      return st.error();
    namespace fs = std::filesystem;
    if (!c.calibration_path.empty() && !fs::path(c.calibration_path).is_absolute())
      c.calibration_path =
          (fs::path(path).parent_path() / c.calibration_path).lexically_normal().string();
  }
  return c;
}

}  // namespace mct
