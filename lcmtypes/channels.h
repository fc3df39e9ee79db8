// Default LCM URL and channel names of the mctrack tracking service (docs/lcm.md).
// The names below are the defaults; the service takes the actual names from its config.
#pragma once

#include <string>
#include <string_view>

namespace mct::lcm_channels {

// Multicast on the local host only (ttl=0): nothing leaves the machine unless configured.
inline constexpr std::string_view kDefaultUrl = "udpm://239.255.76.67:7667?ttl=0";
inline constexpr std::string_view kStatus = "MCTRACK_STATUS";
inline constexpr std::string_view kSync = "MCTRACK_SYNC";  // mctrack.camera_sync_t, 1 Hz
// mctrack.camera_health_t: bumped-camera detection, 1 Hz and on every change.
inline constexpr std::string_view kCameraHealth = "MCTRACK_CAMERA_HEALTH";

// mctrack.object_pose_t of one object, e.g. "MCTRACK_POSE_wand".
inline std::string Pose(std::string_view object_id) {
  return "MCTRACK_POSE_" + std::string(object_id);
}
// mctrack.marker_detections_t of one camera, e.g. "MCTRACK_DETECTIONS_cam0".
inline std::string Detections(std::string_view camera_id) {
  return "MCTRACK_DETECTIONS_" + std::string(camera_id);
}

}  // namespace mct::lcm_channels
