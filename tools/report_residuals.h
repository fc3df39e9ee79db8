// Residuals of a calibration against a session's detections, for `mctrack report --html`.
//
// A residual is one marker corner: detected pixel minus the projection (distortion included) of
// that corner under the calibration and the trajectory pose of its object in that frame set:
// camera_from_marker = inv(rig_from_camera) * rig_from_object[frame] * object_from_marker.
// Only detections of a mapped marker (one of the calibration's objects) in a frame set that has
// a trajectory row for that object give residuals; the rest are counted. These are fit
// residuals when the session is the one the calibration was made from, test residuals for
// another session of the same rig (its trajectory must then come from that session).
//
// Co-visibility: counts[i][j] = number of (frame set, marker id) that calibration cameras i and
// j both detected (any marker id, mapped or not); counts[i][i] = detections of camera i.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/result.h"
#include "core/evaluation/transfer.h"
#include "core/geometry/calibration.h"
#include "core/markers/detection.h"

namespace mct::tools {

struct ResidualOptions {
  int histogram_bins = 30;  // bins over [0, histogram_max_px); larger ones are `overflow`
  double histogram_quantile =
      0.99;              // histogram_max_px = this quantile of all residuals, rounded up
  int map_columns = 16;  // residual map cells across the image (rows keep cells square)
  bool Check(std::string* why) const;
};

struct CameraResiduals {
  std::string id;
  int width = 0, height = 0;
  PixelErrorStats stats;       // corner residual lengths, px
  std::vector<int> histogram;  // histogram_bins counts, shared range (ResidualReport)
  int overflow = 0;            // residuals >= histogram_max_px
  int map_columns = 0, map_rows = 0;
  double map_cell_px = 0.0;               // side of a map cell in image pixels
  std::vector<int> map_count;             // row-major, map_rows x map_columns, by detected corner
  std::vector<double> map_mean_px;        // mean residual length in the cell (0 where empty)
  std::vector<Eigen::Vector2d> map_mean;  // mean residual vector (detected - projected), px
};

struct ResidualReport {
  double histogram_max_px = 0.0;
  std::vector<CameraResiduals> cameras;             // calibration order
  std::vector<std::vector<long>> covisibility;      // calibration order, see above
  int trajectory_rows = 0;                          // rows of the calibration's objects
  int rows_matched = 0;                             // ... whose frame is in the session
  long detections = 0;                              // in calibrated cameras
  long detections_used = 0;                         // gave residuals
  long detections_unmapped = 0;                     // marker in no object of the calibration
  long detections_unposed = 0;                      // no trajectory row for its object and frame
  long corners_not_projected = 0;                   // behind the camera / outside its model
  std::vector<std::string> cameras_not_calibrated;  // session camera ids absent from it
};

// Errors: no session camera is in the calibration; none of the trajectory's frames is in the
// session (the wrong session for this calibration).
Result<ResidualReport> ComputeResiduals(const Calibration& calibration,
                                        const std::vector<TrajectoryRow>& trajectory,
                                        const DetectionSession& session,
                                        const ResidualOptions& options = {});

}  // namespace mct::tools
