// Per-frame-set tracking of one rigid object (paper eq. 26): rig_from_object minimising the robust
// reprojection error of every detected corner of the object's markers in every camera, cameras
// (rig_from_camera, intrinsics) and object_from_marker fixed from a Calibration.
//
// State machine (TrackState), one transition per Track() call:
//   kSearching --pose--> kTracking                 (first sight; always a cold start)
//   kTracking  --pose--> kTracking                 (warm start from the prediction; cold start
//                                                   only if the warm solve fails)
//   kTracking  --no pose, misses < N--> kTracking  (coasting: the next call still warm starts)
//   kTracking  --no pose, N-th miss in a row--> kLost   (N = lost_after_frames)
//   kLost      --pose--> kTracking                 (re-acquired by a cold start)
//   any        --Reset()--> kSearching
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/markers/detection.h"
#include "core/markers/ippe.h"
#include "core/tracking/pose_problem.h"
#include "core/tracking/pose_solver.h"
#include "core/tracking/prediction.h"
#include "core/tracking/tracker_options.h"

namespace mct {

enum class TrackState { kSearching, kTracking, kLost };
const char* TrackStateName(TrackState state);

// Why a Track() call produced no pose.
enum class TrackFailure {
  kNone,
  kNoDetections,  // no finite detection of this object's markers
  kNoCandidate,   // cold start: IPPE failed on every detection
  kNotConverged,  // LM did not converge / pose not finite
  kDegenerate,    // too few markers, corner behind a camera, or J^T W J rank deficient
  kHighResidual,  // RMS above max_rms_px after outlier rejection
  kAmbiguous,     // one camera: a second, flipped minimum explains the corners about as well
                  // (cost ratio below min_ambiguity_ratio), so neither pose can be trusted
};
const char* TrackFailureName(TrackFailure failure);

struct TrackSummary {
  int64_t t_ns = 0;
  bool has_pose = false;
  Rigid3d rig_from_object;  // object frame = the calibration's object frame
  // 6x6 covariance, order [w (rad), v (m)] as in pose_problem.h: rotation about the object
  // origin in rig axes, then the object origin's position in the rig frame. Zero without pose.
  Matrix6d covariance = Matrix6d::Zero();
  double rms_px = 0.0;          // corner distance RMS over the used corners
  double cost = 0.0;            // robust cost sum rho(|r|^2), px^2
  int cameras = 0;              // cameras with at least one used detection
  int markers = 0;              // distinct markers used
  int detections = 0;           // (camera, marker) observations used
  int corners = 0;              // = 4 x detections
  int iterations = 0;           // LM steps over all solves of this call
  int jacobian_passes = 0;      // full residual + Jacobian evaluations of the accepted solve
  int chord_passes = 0;         // residual + chord-gradient evaluations of the accepted solve
  int outliers_rejected = 0;    // detections dropped by the per-detection RMS test
  int invalid_detections = 0;   // detections of this object with a non-finite corner (ignored)
  int ippe_solved = 0;          // cold start: IPPE solves done here (not given by the caller)
  int skew_moved = 0;           // detections moved to the set's time (skew_compensation)
  int excluded_detections = 0;  // detections of cameras excluded (SetExcludedCameras), unused
  bool cold_start = false;      // the pose came from IPPE candidates, not from the prediction
  // The pose was too far from the constant-velocity prediction (velocity_restart_factor): the
  // next prediction is this pose, not the jump extrapolated.
  bool velocity_restarted = false;
  // Single-camera solves (the others have no planar flip): robust cost of the other, flipped
  // local minimum over the reported one's; +inf when the flip converged back to the same
  // minimum or was not tested (2+ cameras). Below min_ambiguity_ratio: no pose (kAmbiguous),
  // unless a recent unambiguous pose's prediction chose one (then possibly below 1).
  double ambiguity_ratio = std::numeric_limits<double>::infinity();
  TrackState state = TrackState::kSearching;  // state after this call
  TrackFailure failure = TrackFailure::kNone;
};

// Squared normalised radius (x^2 + y^2 of p / z) beyond which a point is outside the camera's
// image (with a 10% allowance); +inf if an image corner does not unproject.
double FieldOfViewR2(const Camera& camera);

TrajectoryRow ToTrajectoryRow(const TrackSummary& summary, const std::string& object,
                              int64_t frame);

class ObjectTracker {
 public:
  // OK if options.Check(), the object index exists, it has markers of positive size and every
  // camera passes Camera::Check().
  static Status Validate(const Calibration& calibration, int object_index,
                         const TrackerOptions& options);
  // Requires Validate() to pass (asserted). Copies what it needs from the calibration.
  ObjectTracker(const Calibration& calibration, int object_index, const TrackerOptions& options);

  // per_camera[i] = detections of calibration.cameras[i] (raw pixels); missing trailing cameras
  // have no detections, extra entries are ignored, ids not on this object are ignored.
  // No heap allocation on the warm path (buffers sized for every marker in every camera).
  TrackSummary Track(std::span<const std::vector<MarkerObservation>> per_camera, int64_t t_ns);
  // The same, with IPPE hypotheses already solved elsewhere (the daemon's per-camera detection
  // threads, in parallel): hypotheses[c][j] belongs to per_camera[c][j], solved with this
  // calibration's camera c and marker size; a missing entry (short vector, nullopt) is solved
  // here. Only a cold start uses them.
  TrackSummary Track(std::span<const std::vector<MarkerObservation>> per_camera,
                     std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
                     int64_t t_ns);
  // The same for cameras exposed off the set's time: camera_offset_ns[c] = camera c's exposure
  // time minus t_ns (missing entries: 0). With options.skew_compensation each camera's corners
  // are moved to t_ns by the constant-velocity model (TrackerOptions), then solved as above.
  TrackSummary Track(std::span<const std::vector<MarkerObservation>> per_camera,
                     std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
                     std::span<const int64_t> camera_offset_ns, int64_t t_ns);

  // Warm-start pose for time t_ns from the motion model; nullopt before the first pose.
  std::optional<Rigid3d> Predict(int64_t t_ns) const;
  // Whether Predict(t_ns) extrapolates a velocity (two poses within max_prediction_gap_ns).
  bool Extrapolates(int64_t t_ns) const;
  // *out = the object's markers as camera `camera_index` should see them at t_ns (Predict()
  // pose): only markers facing the camera (cos between the face normal and the direction to the
  // camera above options.prediction_min_facing_cos) with all 4 corners in front of it and at
  // least options.prediction_margin_px inside the image. Empty unless the state is kTracking
  // (searching or lost: no trustworthy pose) or for a camera index out of range. No heap
  // allocation once out has the capacity for every marker.
  void PredictMarkerCorners(int64_t t_ns, int camera_index,
                            std::vector<MarkerPrediction>* out) const;
  // Same, appended to *out (for several objects in one list).
  void AppendMarkerPredictions(int64_t t_ns, int camera_index,
                               std::vector<MarkerPrediction>* out) const;
  int num_markers() const { return static_cast<int>(markers_.size()); }
  // After a Track() that returned a pose: the detections that pose used (outliers rejected by
  // the accepted solve left out), as sorted, distinct calibration camera indices and marker ids.
  // Empty after a Track() without pose. No heap allocation once the vectors have capacity.
  void UsedObservations(std::vector<int>* camera_indices, std::vector<int>* marker_ids) const;
  void Reset();

  // Cameras whose detections the following Track() calls leave out of the solve (a camera
  // suspected to have moved, bump_detector.h); excluded[c] != 0 excludes camera c, missing
  // entries are not excluded. Their detections are still kept for AppendLeaveOneOut.
  void SetExcludedCameras(std::span<const char> excluded);
  // A healed camera (camera_heal.h): its rig_from_camera from the next Track() on. No allocation.
  void SetRigFromCamera(int camera, const Rigid3d& rig_from_camera);
  // After a Track() that returned a pose (else nothing): for every camera c with detections in
  // that set and >= 2 OTHER cameras used by the pose, appends to (*per_camera_rms)[c] the corner
  // RMS (px) of each of c's detections (outliers and excluded ones included) under the pose
  // solved without camera c, deflated by the spread the others' pose uncertainty adds
  // (sqrt(2 sum |r|^2 / sum (2 + tr J (H - H_c)^-1 J^T)): the corner noise, whatever the
  // geometry, when c did not move). Linearised leave-one-out: from the accepted pose x, with camera
  // c's part H_c, g_c of the IRLS normal equations, dx = -(H - H_c)^-1 (g - g_c) and each
  // residual r + J dx (exact to second order in dx, which is ~ the bump's share of the fused
  // pose: well below the noise). One Jacobian pass over the set's corners plus a 6x6 solve per
  // camera; no heap allocation once each vector has capacity for every marker.
  void AppendLeaveOneOut(std::vector<std::vector<double>>* per_camera_rms);

  TrackState state() const { return state_; }
  const std::string& object_id() const { return object_id_; }
  bool HasMarker(int marker_id) const { return MarkerSlot(marker_id) >= 0; }
  const TrackerOptions& options() const { return options_; }

 private:
  struct Detection {
    int camera;
    int marker;  // slot in markers_
    const MarkerObservation* observation;
    const MarkerPoseHypotheses* hypotheses;  // given by the caller, or null
  };
  struct MarkerModel {
    int id;
    double size;
    Rigid3d object_from_marker;
    std::array<Eigen::Vector3d, 4> corners_object;
  };
  struct Attempt {
    bool valid = false;
    TrackFailure failure = TrackFailure::kNone;
    Rigid3d pose;
    double cost = 0.0;
    double squared_error = 0.0;
    int iterations = 0;
    int jacobian_passes = 0, chord_passes = 0;
    int rejected = 0;
    int cameras = 0, markers = 0, detections = 0, corners = 0;
    Matrix6d covariance = Matrix6d::Zero();
    double ambiguity_ratio = std::numeric_limits<double>::infinity();
    bool by_prediction = false;  // an ambiguous minimum chosen by the prediction (no anchor)
  };

  int MarkerSlot(int marker_id) const;
  void Gather(std::span<const std::vector<MarkerObservation>> per_camera,
              std::span<const std::vector<std::optional<MarkerPoseHypotheses>>> hypotheses,
              TrackSummary* summary);
  Attempt SolveWithRejection(const Rigid3d& start);
  // The checks after the last solve of an attempt (active_ = its detections): counts, validity,
  // covariance.
  void Finish(const PoseSolveSummary& s, Attempt* a);
  // ambiguity.cc: for a valid single-camera attempt, solves from the pose flipped about the
  // camera's line of sight (the two-fold ambiguity of a planar target) on the same detections;
  // keeps the lower minimum, sets ambiguity_ratio, and invalidates the attempt (kAmbiguous)
  // when the ratio is below options_.min_ambiguity_ratio, unless an unambiguous pose at most
  // max_ambiguous_bridge_ns old started an unbroken run of poses and the prediction is much
  // nearer to one of the two minima (that one is kept; by_prediction set).
  void CheckAmbiguity(const std::optional<Rigid3d>& prediction, int64_t t_ns, Attempt* a);
  bool RejectOutliers(int* rejected);
  Attempt ColdStart(const std::optional<Rigid3d>& prediction, TrackFailure* failure,
                    int* ippe_solved);
  double ScoreAll(const Rigid3d& pose);
  void Accept(const Attempt& attempt, int64_t t_ns, TrackSummary* summary);
  // After Accept: `prediction` made with a velocity (extrapolated) missed the accepted pose by
  // a jump (TrackerOptions::velocity_restart_factor): the velocity restarts from it.
  void RestartVelocityAfterJump(const std::optional<Rigid3d>& prediction, bool extrapolated,
                                TrackSummary* summary);
  // skew.cc: moves corners_ of cameras with a non-zero offset to t_ns; returns detections moved.
  int CompensateSkew(std::span<const int64_t> camera_offset_ns, int64_t t_ns);
  void Miss(TrackFailure failure, TrackSummary* summary);

  TrackerOptions options_;
  std::string object_id_;
  std::vector<TrackerCamera> cameras_;
  std::vector<Rigid3d> rig_from_camera_;
  std::vector<MarkerModel> markers_;  // sorted by id
  std::vector<double> fov_r2_;        // per camera: FieldOfViewR2 (prediction.cc)

  // Per-call buffers, reserved for every marker in every camera.
  std::vector<Detection> detections_;
  std::vector<PoseCorner> corners_;
  std::vector<char> active_;       // detections used by the current / accepted solve
  std::vector<char> best_active_;  // cold start: active_ of the best attempt so far
  std::vector<char> all_active_;
  std::vector<double> rms_;
  std::vector<double> scratch_;
  std::vector<char> marker_used_;
  std::vector<char> camera_used_;
  PoseWorkspace workspace_;
  // Cold start's lists (tracker_solve.cc): its IPPE solutions per detection, and the candidate
  // poses (two per top detection, and the prediction).
  struct ColdHypotheses {
    double ratio;
    int detection;
    MarkerPoseHypotheses h;
  };
  struct ColdCandidate {
    double score;
    Rigid3d pose;
    int order;  // made in this order: the tie-break
  };
  std::vector<ColdHypotheses> cold_hypotheses_;
  std::vector<ColdCandidate> cold_candidates_;

  // Excluded cameras (SetExcludedCameras) and their detections of the current set, and the
  // leave-one-out buffers (leave_one_out.cc), all sized for every marker in every camera.
  std::vector<char> excluded_;
  std::vector<PoseCorner> excluded_corners_;  // detection = index into excluded_cameras_
  std::vector<int> excluded_cameras_;         // per excluded detection: its camera
  std::vector<Eigen::Vector2d> loo_r_;
  std::vector<Eigen::Matrix<double, 2, 6>> loo_J_;
  std::vector<char> loo_front_;  // per corner: in front of its camera
  std::vector<Matrix6d> loo_H_;  // per camera
  std::vector<Vector6d> loo_g_;
  std::vector<Vector6d> loo_dx_;
  std::vector<Matrix6d> loo_Hinv_;
  std::vector<char> loo_camera_;  // per camera: 1 used by the pose, 2 leave-one-out solved

  TrackState state_ = TrackState::kSearching;
  int misses_ = 0;
  bool has_last_ = false, has_prev_ = false;
  Rigid3d last_pose_, prev_pose_;
  int64_t last_t_ns_ = 0, prev_t_ns_ = 0;
  // Time of the last pose that was not ambiguous (CheckAmbiguity): only a prediction this recent
  // may choose between two minima, so a branch is never followed on predictions alone.
  bool has_anchor_ = false;
  int64_t anchor_t_ns_ = 0;
};

}  // namespace mct
