// MC-Mapper (Sarmadi et al. 2019): from synchronised marker detections of N fixed cameras, the
// rig (rig_from_camera), the rigid marker object (object_from_marker) and rig_from_object per
// frame, by IPPE hypotheses -> pair-wise medoids -> MST -> per-frame poses -> bundle adjustment
// (paper eq. 7, Ceres, distortion inside the projection).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/markers/detection.h"

namespace mct {

// The smallest corner noise (px, 2-D RMS per corner) a recording's own estimate is taken as:
// per-detection fits cannot see errors that move or scale a whole marker, so estimates below
// this (exact corners, very precise ones) are not what a bundle adjustment meets. Shared by the
// certificate's judgement and the grouping of objects.
constexpr double kCornerNoiseFloorPx = 0.05;
namespace mapping {
struct HypothesisSet;
struct BuiltHypotheses;
}  // namespace mapping

struct MapperOptions {
  double tau_e = 2.0;            // keep both IPPE solutions when ambiguity ratio < tau_e (eq. 9)
  double tau_n = 10.0;           // edge weight penalty below tau_n observations (eq. 16)
  std::string reference_camera;  // empty: the first camera of the session
  int reference_marker = -1;     // -1: the smallest marker id that is mapped
  // Markers with fewer usable detections are not mapped (reported): a detector's false positive
  // (an id not on the object) is typically seen once or twice, and would get a meaningless pose.
  int min_marker_observations = 5;
  std::string object_id = "object";
  bool refine_intrinsics = false;
  // A final RMS above this (px) means a wrong optimum (typically frames left on the wrong IPPE
  // solution with small markers: 3.2-15 px measured; a right one ends near the corner noise,
  // 0.1-0.5 px synthetic, 1.7 px on the TagSLAM recording): the mapper re-initialises
  // differently, up to max_attempts runs in all (each costs a full run), keeps the lowest robust
  // cost. 2.5 px sits between real-data noise floors and the lowest wrong optimum seen.
  double retry_above_rms_px = 2.5;
  // ... and when its detections contradict it (mapping::CheckBasins): more of them decisively
  // prefer another IPPE basin than the solution's, one by one, than prefer its, and more than
  // this fraction of them. Measured (docs/benchmarks.md): right solutions 30 against / 129 for
  // (2 cm markers), 25 / 61 (caliscope); a mirrored optimum at 2.1x the noise 234 / 53. The
  // fraction keeps a handful of decisive detections from deciding; >= 1: not checked.
  double retry_contradicted_fraction = 0.05;
  int max_attempts = 6;
  double huber_px = 2.0;  // robust loss scale on a detection's corner RMS, px
  // > 0: after the first bundle adjustment, a detection seen more steeply than this (deg between
  // the marker's normal and the line of sight) gets a free size factor in the final solve (its
  // frame, camera and marker keeping enough others): the detector's corners make steep views
  // slightly too large, a size error that no residual shows and that moves each camera along its
  // line of sight by its share of steep views (docs/benchmarks.md). Their direction and shape
  // still count. Not with refine_intrinsics.
  double max_view_angle_deg = 50.0;
  // After the bundle adjustment, re-score every frame against its IPPE alternatives on all
  // corners of all cameras (frame_check.h); re-solve the frames that improve, then re-run the
  // BA. Catches single flipped frames that leave the overall RMS low (no retry fires).
  bool recheck_frames = true;
  // A frame whose rotation its own corners determine worse than this (1-sigma, deg, at the final
  // corner RMS) is dropped from the trajectory and counted; <= 0: keep every frame. 5 deg = the
  // flip check's basin separation (FrameCheckOptions::min_rotation_deg): beyond it the pose
  // cannot even be told from another IPPE basin.
  double max_frame_rotation_std_deg = 5.0;
  int max_iterations = 100;
  double function_tolerance = 1e-9;
  int medoid_samples = 64;  // candidates of the sampled medoid (exact when s <= this)
  int num_threads = 1;      // the bundle adjustment's (Ceres): >1 is faster but not reproducible
  // The work outside the bundle adjustment (frame poses, resection, re-checks, the certificate's
  // fits) on this many threads, each item alone and reduced in order: the same result bit for bit
  // for every count. 0: one per core.
  int geometry_threads = 0;
  uint64_t seed = 1;
  // false: a camera that cannot be mapped is an Error (a calibration missing a camera is
  // useless); true: it is left out of the calibration and reported.
  bool allow_unmapped_cameras = false;
  std::function<void(const std::string& stage, double fraction)> progress;  // may be empty
  bool Check(std::string* why) const;
};

struct CameraReport {
  std::string id;
  int observations = 0;  // marker detections used
  double rms_px = 0.0;
  bool mapped = false;
  std::string why_not;  // when !mapped
};

struct MarkerReport {
  int id = -1;
  int observations = 0;
  double rms_px = 0.0;
  bool mapped = false;
  std::string why_not;
};

struct MapperSummary {
  std::vector<CameraReport> cameras;
  std::vector<MarkerReport> markers;
  int frames_total = 0;
  int frames_posed = 0;
  std::map<std::string, int> skipped;  // reason -> count (frames or detections)
  // Detections seen more steeply than max_view_angle_deg, fitted with their size free.
  int size_free_detections = 0;
  std::vector<std::string> warnings;
  double initial_rms_px = 0.0;
  double final_rms_px = 0.0;
  // The final solution's basin vote (mapping::CheckBasins, as retry_contradicted_fraction
  // judged it): judged detections, for, against; -1 when not checked (the certificate then
  // votes itself).
  int basin_detections = -1;
  int basin_for = 0;
  int basin_against = 0;
  int iterations = 0;
  double init_seconds = 0.0;
  double solve_seconds = 0.0;
};

struct MapperResult {
  Calibration calibration;                // one object (options.object_id)
  std::vector<TrajectoryRow> trajectory;  // one row per posed frame
  MapperSummary summary;
};

// Fails (with a message naming cameras / markers) when nothing sensible can be solved, e.g. the
// reference camera has no detections or the camera graph is disconnected.
// hypotheses (may be null) receives the IPPE hypotheses it mapped from (rare markers dropped),
// for ComputeCertificate, which would otherwise build them again. built (may be null): the
// session's hypotheses already built (BuildHypotheses with options.tau_e; moved from), mapped
// instead of being built again; built with another tau_e, they are built again.
Result<MapperResult> RunMapper(const DetectionSession& session, const MapperOptions& options,
                               mapping::HypothesisSet* hypotheses = nullptr,
                               mapping::BuiltHypotheses* built = nullptr);

}  // namespace mct
