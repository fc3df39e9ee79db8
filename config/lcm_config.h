// The `lcm:` section of a mctrackd config (transport url and channel names): one table of its
// keys, used by the daemon's reader (daemon/daemon_config.h) and by `mctrack listen`, which reads
// only this section and `objects` (the calibration the file names need not exist there).
#pragma once

#include <string>
#include <vector>

#include "core/base/result.h"

namespace YAML {
class Node;
}

namespace mct {
namespace bind {
class Binder;
}

struct LcmOptions {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";            // udpm://, memq:// or file://
  std::string pose_channel_prefix = "MCTRACK_POSE_";              // + object id
  std::string detections_channel_prefix = "MCTRACK_DETECTIONS_";  // + camera id
  std::string status_channel = "MCTRACK_STATUS";
  std::string sync_channel = "MCTRACK_SYNC";  // camera_sync_t, 1 Hz with the status
  std::string camera_health_channel = "MCTRACK_CAMERA_HEALTH";  // camera_health_t
  bool publish_detections = false;
  // Scale-out (docs/scale-out.md): a `role: detect` node publishes node_detections_t on
  // prefix + camera id and node_status_t on node_status_channel; `role: fuse` subscribes to them.
  std::string node_detections_channel_prefix = "MCTRACK_NODE_DETECTIONS_";
  std::string node_status_channel = "MCTRACK_NODE_STATUS";
  // role fuse publishes marker_predictions_t for each received camera on prefix + camera id;
  // role detect subscribes for its own cameras.
  std::string predictions_channel_prefix = "MCTRACK_PREDICTIONS_";
  // node_clock_t (each node's PTP offset, 1 Hz) of roles detect and fuse, on the node
  // detections' URL (NodeDetectionsUrl); role fuse subscribes.
  std::string node_clock_channel = "MCTRACK_NODE_CLOCK";
  // Separate LCM URLs (another port, docs/scale-out.md "Channels and URLs") for the detection
  // nodes' node_detections_t and for the fusion node's predictions; empty: `url`. LCM's udpm
  // receiver takes every datagram of its group and port into the process and drops the
  // channels nobody subscribed to only there: on one URL every node and every pose subscriber
  // receives every camera's detections and predictions (~7 700 datagrams/s at 64 cameras).
  std::string node_detections_url;
  std::string predictions_url;
  const std::string& NodeDetectionsUrl() const {
    return node_detections_url.empty() ? url : node_detections_url;
  }
  const std::string& PredictionsUrl() const {
    return predictions_url.empty() ? url : predictions_url;
  }
  // predictions_per_node: each detection node's predictions on a port of its own, derived from
  // its node id (NodePredictionsUrl): a node's socket then receives only its own cameras'
  // predictions instead of every camera's (docs/scale-out.md "URLs"). The same value on every
  // node; the fusion node sends each camera's predictions to the node it last heard it from.
  bool predictions_per_node = false;
  // The URL node `node_id` receives its predictions on: PredictionsUrl() itself, or with
  // predictions_per_node its port + 1 + (FNV-1a 32 of node_id) % kPredictionPorts.
  std::string NodePredictionsUrl(const std::string& node_id) const;
  // "key: what" (url format, empty prefixes, channel length).
  bool Check(std::string* why = nullptr) const;
};
inline constexpr size_t kMaxLcmChannel = 63;
inline constexpr int kPredictionPorts =
    64;  // predictions_per_node: ports base+1 .. base+64  // LCM_MAX_CHANNEL_NAME_LENGTH
// A udpm:// URL with recv_buf_size=bytes added unless it names one (other schemes unchanged).
// On Linux LCM leaves the receive socket at net.core.rmem_default (208 kB on Debian: ~170
// small datagrams); the kernel caps the request at net.core.rmem_max (doubled) and LCM warns
// when it got less than asked (docs/scale-out.md, "URLs").
std::string UdpmWithRecvBuf(const std::string& url, int bytes);
inline constexpr int kNodeRecvBufBytes = 2 * 1024 * 1024;  // the scale-out receivers' default

// Binds the mapping n (at key path `key`, e.g. "lcm") into *o, with the value checks of Check()
// reported at the offending key's line.
Status BindLcmOptions(const bind::Binder& b, const YAML::Node& n, const std::string& key,
                      LcmOptions* o);
// A list of ids (objects).
Status BindIdList(const bind::Binder& b, const YAML::Node& n, const std::string& key,
                  std::vector<std::string>* ids);

struct LcmListenConfig {
  LcmOptions lcm;
  std::vector<std::string> objects;  // empty when the file has no objects list
  // The `calibration` key resolved as mctrackd resolves it (a relative path against the config's
  // folder); empty when absent. Read here, not opened (`mctrack recalibrate --install`).
  std::string calibration_path;
  std::vector<std::string> camera_ids;  // cameras[].id (the rest of each entry is not read)
};
// The lcm section, objects list and calibration path of a mctrackd config. The whole file must be
// valid YAML without duplicate keys; the other keys are the daemon's and not read here.
Result<LcmListenConfig> ReadLcmSection(const std::string& path);

}  // namespace mct
