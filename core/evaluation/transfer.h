// Calibration quality on real recordings without ground truth. Cross-camera transfer error: the
// object pose camera_a_from_object fitted to camera a's corners alone, moved into camera b by
// b_from_a = inv(rig_from_b) * rig_from_a, projected (distortion included) against b's corners.
#pragma once

#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/markers/detection.h"

namespace mct {

struct TransferOptions {
  std::string object_id;           // empty: the calibration's first object
  int min_source_markers = 1;      // markers of the layout camera a must see to pose the object
  double max_source_rms_px = 0.0;  // > 0: skip source poses fitting a's own corners worse
  int max_iterations = 20;         // Gauss-Newton / LM steps of the single-camera pose refinement
  // Non-empty: only these marker ids are used (e.g. to compare two layouts on the same corners
  // when one of them also mapped spurious detections).
  std::set<int> marker_ids;
  bool Check(std::string* why) const;
};

struct PixelErrorStats {
  int count = 0;
  double median_px = 0.0;
  double p90_px = 0.0;
  double mean_px = 0.0;
  double max_px = 0.0;
};
// Order statistics of corner distances (px); an empty input gives count 0 and zeros.
PixelErrorStats ComputePixelErrorStats(std::vector<double> errors);

struct TransferErrorSummary {
  PixelErrorStats all;     // over every transferred corner of every (frame, a, b)
  double median_px = 0.0;  // = all.median_px (shortcuts)
  double p90_px = 0.0;
  double mean_px = 0.0;
  int corners = 0;
  int frame_sets = 0;             // frame sets where >= 2 cameras saw the object
  int transfers = 0;              // (frame set, a, b) evaluations
  PixelErrorStats source_fit;     // residual of camera a's own single-camera fit
  int source_poses_rejected = 0;  // too few markers, IPPE failure, rms above the limit
  int corners_not_projected = 0;  // behind camera b / outside its model
  int detections_ignored = 0;     // markers absent from the object layout
  // (camera a id, camera b id) -> stats of the corners transferred from a into b.
  std::map<std::pair<std::string, std::string>, PixelErrorStats> per_pair;
};

// Cameras are matched by id between the calibration (intrinsics and extrinsics used) and the
// session; session cameras absent from the calibration are an Error.
Result<TransferErrorSummary> CrossCameraTransferError(const Calibration& calibration,
                                                      const DetectionSession& session,
                                                      const TransferOptions& options);

// Plain reprojection of calibration + trajectory against the detections: for each trajectory
// row, camera_from_marker = inv(rig_from_camera) * rig_from_object * object_from_marker.
struct ReprojectionSummary {
  PixelErrorStats all;
  std::map<std::string, PixelErrorStats> per_camera;  // camera id -> corner errors
  int frames = 0;                                     // trajectory rows matched to a frame set
};
Result<ReprojectionSummary> ReprojectTrajectory(const Calibration& calibration,
                                                const std::vector<TrajectoryRow>& trajectory,
                                                const DetectionSession& session,
                                                const std::string& object_id = "");

// Flatness of a layout: max distance (m) of the marker centres from their least-squares plane.
double MaxCentreDistanceFromPlane(const RigidObject& object);

}  // namespace mct
