// Several rigid objects of one Calibration, one ObjectTracker each. Objects have disjoint marker
// id sets, so each detection belongs to at most one object; objects are solved independently.
// With options.bump_detector.enabled, one BumpDetector over the rig's cameras: after every set,
// each camera's leave-one-out residuals of all objects (ObjectTracker::AppendLeaveOneOut) give
// one sample (the lower median of its detections' RMS), and a suspect camera is excluded from
// every object's solve from the next set on (bump_detector.h states the policy).
#pragma once

#include <span>
#include <vector>

#include "core/tracking/tracker.h"

namespace mct {

class MultiObjectTracker {
 public:
  // Error if an object fails ObjectTracker::Validate or two objects share a marker id.
  static Result<MultiObjectTracker> Create(const Calibration& calibration,
                                           const TrackerOptions& options);

  // One summary per object, in calibration order; *out is resized (no allocation once sized).
  void Track(std::span<const std::vector<MarkerObservation>> per_camera, int64_t t_ns,
             std::vector<TrackSummary>* out);
  // With hypotheses solved by the caller (ObjectTracker::Track).
  void Track(std::span<const std::vector<MarkerObservation>> per_camera,
             std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
             int64_t t_ns, std::vector<TrackSummary>* out);
  // With each camera's exposure offset from t_ns (ObjectTracker::Track, skew compensation).
  void Track(std::span<const std::vector<MarkerObservation>> per_camera,
             std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
             std::span<const int64_t> camera_offset_ns, int64_t t_ns,
             std::vector<TrackSummary>* out);

  // Markers of every object as camera `camera_index` should see them at t_ns (see
  // ObjectTracker::PredictMarkerCorners), objects in calibration order; *out is cleared first.
  void PredictMarkerCorners(int64_t t_ns, int camera_index,
                            std::vector<MarkerPrediction>* out) const;
  int size() const { return static_cast<int>(trackers_.size()); }
  ObjectTracker& object(int i) { return trackers_[i]; }
  const ObjectTracker& object(int i) const { return trackers_[i]; }
  void Reset();
  // Empty (num_cameras() 0) when the detector is disabled.
  const BumpDetector& bump_detector() const { return bump_; }
  // Whether camera c was left out of the last Track() (suspect before it).
  bool excluded(int c) const { return !excluded_.empty() && excluded_[c] != 0; }
  // Camera c's healed rig_from_camera (camera_heal.h) in every object's tracker, and c
  // re-admitted to the solves (BumpDetector::Readmit). No allocation.
  void Heal(int c, const Rigid3d& rig_from_camera);

 private:
  void UpdateBumpDetector(int64_t t_ns);

  std::vector<ObjectTracker> trackers_;
  BumpDetector bump_;
  std::vector<std::vector<double>> loo_rms_;  // per camera, capacity: every marker of every object
  std::vector<char> excluded_;                // per camera
};

}  // namespace mct
