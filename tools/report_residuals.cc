#include "tools/report_residuals.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

namespace mct::tools {

bool ResidualOptions::Check(std::string* why) const {
  if (histogram_bins < 1 || histogram_bins > 1000) {
    *why = "histogram_bins must be in 1..1000";
    return false;
  }
  if (!(histogram_quantile > 0.0 && histogram_quantile <= 1.0)) {
    *why = "histogram_quantile must be in (0, 1]";
    return false;
  }
  if (map_columns < 1 || map_columns > 256) {
    *why = "map_columns must be in 1..256";
    return false;
  }
  return true;
}

namespace {

struct Corner {
  Eigen::Vector2d pixel;     // detected
  Eigen::Vector2d residual;  // detected - projected
};

// The smallest 1, 2, 2.5 or 5 x 10^k at or above x (x > 0): a histogram range a person reads.
double NiceCeil(double x) {
  const double p = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= x * (1.0 - 1e-12)) return m * p;
  return 10.0 * p;
}

// Session camera index -> calibration camera index (-1: not calibrated).
std::vector<int> MatchCameras(const Calibration& cal, const DetectionSession& s,
                              std::vector<std::string>* missing) {
  std::vector<int> match;
  for (const auto& c : s.cameras) {
    match.push_back(cal.CameraIndex(c.id));
    if (match.back() < 0) missing->push_back(c.id);
  }
  return match;
}

// Marker id -> index of the object that holds it (the first, if a file lists it twice).
std::map<int, int> MarkerOwners(const Calibration& cal) {
  std::map<int, int> owner;
  for (size_t o = 0; o < cal.objects.size(); ++o)
    for (const auto& m : cal.objects[o].markers) owner.emplace(m.id, static_cast<int>(o));
  return owner;
}

void AddCovisibility(const FrameSet& fs, const std::vector<int>& match, ResidualReport* out) {
  std::map<int, std::vector<int>> seen_by;  // marker id -> calibration cameras
  for (size_t i = 0; i < fs.cameras.size() && i < match.size(); ++i) {
    if (match[i] < 0) continue;
    for (const auto& o : fs.cameras[i]) seen_by[o.id].push_back(match[i]);
  }
  for (const auto& [id, cams] : seen_by)
    for (int a : cams)
      for (int b : cams) ++out->covisibility[a][b];
}

void FillCamera(const CalibratedCamera& cc, const std::vector<Corner>& corners,
                const ResidualOptions& o, double hist_max, CameraResiduals* r) {
  r->id = cc.camera.id;
  r->width = cc.camera.width;
  r->height = cc.camera.height;
  std::vector<double> lengths;
  r->histogram.assign(o.histogram_bins, 0);
  r->map_columns = o.map_columns;
  r->map_cell_px = static_cast<double>(r->width) / o.map_columns;
  r->map_rows = std::max(1, static_cast<int>(std::ceil(r->height / r->map_cell_px)));
  const size_t cells = static_cast<size_t>(r->map_columns) * r->map_rows;
  r->map_count.assign(cells, 0);
  r->map_mean_px.assign(cells, 0.0);
  r->map_mean.assign(cells, Eigen::Vector2d::Zero());
  for (const auto& c : corners) {
    const double e = c.residual.norm();
    lengths.push_back(e);
    if (!(e < hist_max))  // compared before the cast: a huge residual must not overflow an int
      ++r->overflow;
    else
      ++r->histogram[std::min(o.histogram_bins - 1,
                              static_cast<int>(e / hist_max * o.histogram_bins))];
    // Detected corners may lie just outside the image (sub-pixel fits at the border).
    const int cx =
        std::clamp(static_cast<int>(c.pixel.x() / r->map_cell_px), 0, r->map_columns - 1);
    const int cy = std::clamp(static_cast<int>(c.pixel.y() / r->map_cell_px), 0, r->map_rows - 1);
    const size_t k = static_cast<size_t>(cy) * r->map_columns + cx;
    ++r->map_count[k];
    r->map_mean_px[k] += e;
    r->map_mean[k] += c.residual;
  }
  for (size_t k = 0; k < cells; ++k) {
    if (r->map_count[k] == 0) continue;
    r->map_mean_px[k] /= r->map_count[k];
    r->map_mean[k] /= r->map_count[k];
  }
  r->stats = ComputePixelErrorStats(std::move(lengths));
}

// The residual corners of one frame set, per calibration camera.
void FrameResiduals(const Calibration& cal, const DetectionSession& s, const FrameSet& fs,
                    const std::vector<int>& match, const std::map<int, int>& owner,
                    const std::map<int, const TrajectoryRow*>& pose_of_object,
                    std::vector<std::vector<Corner>>* corners, ResidualReport* out) {
  for (size_t i = 0; i < fs.cameras.size() && i < match.size(); ++i) {
    if (match[i] < 0) continue;
    const CalibratedCamera& cc = cal.cameras[match[i]];
    const Rigid3d camera_from_rig = cc.rig_from_camera.Inverse();
    for (const auto& det : fs.cameras[i]) {
      ++out->detections;
      auto own = owner.find(det.id);
      if (own == owner.end()) {
        ++out->detections_unmapped;
        continue;
      }
      auto pose = pose_of_object.find(own->second);
      if (pose == pose_of_object.end()) {
        ++out->detections_unposed;
        continue;
      }
      const MarkerPlacement* m = cal.objects[own->second].Find(det.id);
      const double side = m->size > 0.0 ? m->size : s.MarkerSize(det.id);
      const Rigid3d camera_from_marker =
          camera_from_rig * pose->second->rig_from_object * m->object_from_marker;
      const auto model = MarkerCorners(side);
      ++out->detections_used;
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector2d uv;
        if (!Project(cc.camera, camera_from_marker * model[k], &uv)) {
          ++out->corners_not_projected;
          continue;
        }
        (*corners)[match[i]].push_back({det.corners[k], det.corners[k] - uv});
      }
    }
  }
}

}  // namespace

Result<ResidualReport> ComputeResiduals(const Calibration& cal,
                                        const std::vector<TrajectoryRow>& trajectory,
                                        const DetectionSession& session,
                                        const ResidualOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError(why);
  ResidualReport out;
  const std::vector<int> match = MatchCameras(cal, session, &out.cameras_not_calibrated);
  if (std::all_of(match.begin(), match.end(), [](int m) { return m < 0; }))
    return MakeError("the session and the calibration have no camera id in common");
  const size_t n = cal.cameras.size();
  out.covisibility.assign(n, std::vector<long>(n, 0));

  std::map<std::string, int> object_index;
  for (size_t o = 0; o < cal.objects.size(); ++o) object_index[cal.objects[o].id] = o;
  // frame -> object index -> its trajectory row.
  std::map<int64_t, std::map<int, const TrajectoryRow*>> poses;
  for (const auto& row : trajectory) {
    auto it = object_index.find(row.object);
    if (it == object_index.end()) continue;
    ++out.trajectory_rows;
    poses[row.frame][it->second] = &row;
  }
  const std::map<int, int> owner = MarkerOwners(cal);
  const std::map<int, const TrajectoryRow*> none;
  std::vector<std::vector<Corner>> corners(n);
  std::set<int64_t> matched;
  for (const auto& fs : session.frames) {
    AddCovisibility(fs, match, &out);
    auto p = poses.find(fs.frame);
    if (p != poses.end()) matched.insert(fs.frame);
    FrameResiduals(cal, session, fs, match, owner, p == poses.end() ? none : p->second, &corners,
                   &out);
  }
  for (int64_t f : matched) out.rows_matched += static_cast<int>(poses[f].size());
  if (out.trajectory_rows > 0 && out.rows_matched == 0)
    return MakeError("none of the trajectory's " + std::to_string(out.trajectory_rows) +
                     " frames is in the session: is it the session this calibration was made "
                     "from?");

  std::vector<double> all;
  for (const auto& cam : corners)
    for (const auto& c : cam) all.push_back(c.residual.norm());
  double q = 1.0;  // no residual at all: any range will do
  if (!all.empty()) {
    const size_t k = std::min(all.size() - 1,
                              static_cast<size_t>(options.histogram_quantile * (all.size() - 1)));
    std::nth_element(all.begin(), all.begin() + k, all.end());
    q = all[k];
  }
  out.histogram_max_px = NiceCeil(std::max(q, 1e-3));
  out.cameras.resize(n);
  for (size_t c = 0; c < n; ++c)
    FillCamera(cal.cameras[c], corners[c], options, out.histogram_max_px, &out.cameras[c]);
  return out;
}

}  // namespace mct::tools
