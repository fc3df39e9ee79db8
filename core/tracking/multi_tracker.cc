// MultiObjectTracker: validation of the calibration (disjoint marker ids) and the per-object loop.
#include "core/tracking/multi_tracker.h"

#include <algorithm>
#include <map>

namespace mct {

Result<MultiObjectTracker> MultiObjectTracker::Create(const Calibration& calibration,
                                                      const TrackerOptions& options) {
  std::map<int, std::string> owner;
  for (size_t i = 0; i < calibration.objects.size(); ++i) {
    if (Status s = ObjectTracker::Validate(calibration, static_cast<int>(i), options); !s.ok())
      return s.error();
    const RigidObject& object = calibration.objects[i];
    for (const MarkerPlacement& m : object.markers) {
      auto [it, inserted] = owner.emplace(m.id, object.id);
      if (!inserted)
        return MakeError("tracker: marker " + std::to_string(m.id) + " belongs to objects '" +
                         it->second + "' and '" + object.id + "'");
    }
  }
  MultiObjectTracker multi;
  for (size_t i = 0; i < calibration.objects.size(); ++i)
    multi.trackers_.emplace_back(calibration, static_cast<int>(i), options);
  if (options.bump_detector.enabled) {
    const int cameras = static_cast<int>(calibration.cameras.size());
    multi.bump_ = BumpDetector(cameras, options.bump_detector);
    multi.loo_rms_.resize(cameras);
    for (auto& v : multi.loo_rms_) v.reserve(owner.size());
    multi.excluded_.assign(cameras, 0);
  }
  return multi;
}

void MultiObjectTracker::Track(std::span<const std::vector<MarkerObservation>> per_camera,
                               int64_t t_ns, std::vector<TrackSummary>* out) {
  Track(per_camera, {}, t_ns, out);
}

void MultiObjectTracker::Track(
    std::span<const std::vector<MarkerObservation>> per_camera,
    std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses, int64_t t_ns,
    std::vector<TrackSummary>* out) {
  Track(per_camera, hypotheses, {}, t_ns, out);
}

void MultiObjectTracker::Track(
    std::span<const std::vector<MarkerObservation>> per_camera,
    std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
    std::span<const int64_t> camera_offset_ns, int64_t t_ns, std::vector<TrackSummary>* out) {
  out->resize(trackers_.size());
  const bool bump = bump_.num_cameras() > 0;
  if (bump) {
    for (int c = 0; c < bump_.num_cameras(); ++c) excluded_[c] = bump_.suspect(c);
    for (ObjectTracker& t : trackers_) t.SetExcludedCameras(excluded_);
  }
  for (size_t i = 0; i < trackers_.size(); ++i)
    (*out)[i] = trackers_[i].Track(per_camera, hypotheses, camera_offset_ns, t_ns);
  if (bump) UpdateBumpDetector(t_ns);
}

void MultiObjectTracker::UpdateBumpDetector(int64_t t_ns) {
  for (auto& v : loo_rms_) v.clear();
  for (ObjectTracker& t : trackers_) t.AppendLeaveOneOut(&loo_rms_);
  for (int c = 0; c < bump_.num_cameras(); ++c) {
    std::vector<double>& v = loo_rms_[c];
    if (v.empty()) continue;
    const auto mid = v.begin() + (v.size() - 1) / 2;  // lower median: one bad detection can't
    std::nth_element(v.begin(), mid, v.end());
    bump_.Update(c, *mid, t_ns);
  }
  bump_.EndSet();
}

void MultiObjectTracker::Heal(int c, const Rigid3d& rig_from_camera) {
  for (ObjectTracker& t : trackers_) t.SetRigFromCamera(c, rig_from_camera);
  if (bump_.num_cameras() > c) bump_.Readmit(c);
}

void MultiObjectTracker::PredictMarkerCorners(int64_t t_ns, int camera_index,
                                              std::vector<MarkerPrediction>* out) const {
  out->clear();
  for (const ObjectTracker& t : trackers_) t.AppendMarkerPredictions(t_ns, camera_index, out);
}

void MultiObjectTracker::Reset() {
  for (ObjectTracker& t : trackers_) t.Reset();
}

}  // namespace mct
