#include "tools/install_trajectory.h"

#include <algorithm>
#include <map>

#include "core/geometry/horn.h"
#include "core/tracking/tracker.h"

namespace mct::tools {
namespace {

// The installed object the new one is (the same id, else the one sharing most markers).
int InstalledObject(const Calibration& installed, const RigidObject& fresh) {
  int best = -1;
  size_t best_shared = 0;
  for (size_t k = 0; k < installed.objects.size(); ++k) {
    size_t shared = 0;
    for (const MarkerPlacement& m : fresh.markers)
      shared += installed.objects[k].Find(m.id) ? 1 : 0;
    if (installed.objects[k].id == fresh.id && shared >= 1) return static_cast<int>(k);
    if (shared > best_shared) best = static_cast<int>(k), best_shared = shared;
  }
  return best;
}

}  // namespace

std::optional<TrajectoryAlignment> AlignOnTrajectory(const Calibration& installed,
                                                     const DetectionSession& session,
                                                     const MapperResult& result,
                                                     const std::vector<std::string>& unmoved,
                                                     const Rigid3d& cameras_fit, std::string* why) {
  if (result.calibration.objects.size() != 1) {
    *why = "not one object";
    return std::nullopt;
  }
  const RigidObject& fresh = result.calibration.objects.front();
  const int k = InstalledObject(installed, fresh);
  TrackerOptions options;
  if (k < 0 || !ObjectTracker::Validate(installed, k, options).ok()) {
    *why = "no installed object shares its markers";
    return std::nullopt;
  }
  const RigidObject& old = installed.objects[k];
  ObjectTracker tracker(installed, k, options);
  std::vector<char> excluded(installed.cameras.size(), 1);
  for (size_t c = 0; c < installed.cameras.size(); ++c)
    if (std::find(unmoved.begin(), unmoved.end(), installed.cameras[c].camera.id) != unmoved.end())
      excluded[c] = 0;
  tracker.SetExcludedCameras(excluded);
  std::map<int64_t, Rigid3d> fresh_pose;
  for (const TrajectoryRow& r : result.trajectory) fresh_pose[r.frame] = r.rig_from_object;
  std::vector<Eigen::Vector3d> a, b;
  TrajectoryAlignment out;
  std::vector<std::vector<MarkerObservation>> per_camera(installed.cameras.size());
  for (const FrameSet& fs : session.frames) {
    const auto pose = fresh_pose.find(fs.frame);
    if (pose == fresh_pose.end()) continue;
    for (auto& v : per_camera) v.clear();
    for (size_t c = 0; c < fs.cameras.size() && c < session.cameras.size(); ++c) {
      const int i = installed.CameraIndex(session.cameras[c].id);
      if (i >= 0) per_camera[i] = fs.cameras[c];
    }
    tracker.Reset();  // each frame set on its own (IPPE cold start): no motion model between them
    const TrackSummary s = tracker.Track(per_camera, fs.t_ns);
    if (!s.has_pose) continue;
    ++out.frame_sets;
    for (const MarkerPlacement& m : fresh.markers) {
      const MarkerPlacement* p = old.Find(m.id);
      if (!p) continue;
      // Each calibration's own marker size: a re-measured side (--measured) changes it.
      const auto old_corners = MarkerCorners(p->size), new_corners = MarkerCorners(m.size);
      for (size_t j = 0; j < new_corners.size(); ++j) {
        a.push_back(s.rig_from_object * (p->object_from_marker * old_corners[j]));
        b.push_back(pose->second * (m.object_from_marker * new_corners[j]));
      }
    }
  }
  const auto fit = out.frame_sets >= 3 ? AlignPoints(a, b) : std::nullopt;
  if (!fit) {
    *why = std::to_string(out.frame_sets) + " frame sets posed by the unmoved installed cameras";
    return std::nullopt;
  }
  out.current_from_previous = fit->b_from_a;
  out.points = static_cast<int>(a.size());
  out.rms_m = fit->rms;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : a) centre += p;
  centre /= static_cast<double>(a.size());
  out.shift_m = (out.current_from_previous * centre - cameras_fit * centre).norm();
  out.shift_rad = RotationAngleBetween(out.current_from_previous, cameras_fit);
  return out;
}

}  // namespace mct::tools
