// Internal to the renderer: per-view marker geometry (camera_from_marker, the normalised-image-
// to-plane homography, pixel bounding boxes), the visibility rules and the supersampled drawing.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "capture/sim/scene.h"
#include "core/markers/detection.h"

namespace mct::sim {

// Normalised rays (x, y) with z = 1 at the (W + 1) x (H + 1) pixel corners (u - 0.5, v - 0.5);
// NaN where the camera model cannot be inverted.
struct RayGrid {
  int width = 0, height = 0;  // image size (the grid is one larger)
  std::vector<Eigen::Vector2f> xy;
  const Eigen::Vector2f& at(int corner_u, int corner_v) const {
    return xy[static_cast<size_t>(corner_v) * (width + 1) + corner_u];
  }
};
RayGrid MakeRayGrid(const Camera& cam);

struct MarkerBitmap {
  int cells = 0;            // bits per side including the black border
  std::vector<bool> white;  // row-major, row 0 = top (marker +y)
};

// A marker in front of the camera and facing it (anything else is culled before drawing).
struct Candidate {
  int object = 0, marker = 0;  // indices into scene.objects / object.markers
  int id = -1;
  double size = 0.0;
  double quiet_half = 0.0;  // half side of the marker plus its quiet zone, m
  Rigid3d camera_from_marker;
  Eigen::Matrix3d plane_from_ray;        // H^-1
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;  // inclusive pixel bounding box, clipped to the image
};

// The scene at FrameTimeS(frame) + time_offset_ns (a free-running camera off the frame grid).
std::vector<Candidate> ViewCandidates(const Scene& scene, int camera_index, int frame,
                                      int64_t time_offset_ns = 0);
// Visible markers (corners inside the image by >= 2 px, not occluded at corners or centre by a
// nearer candidate) with exact projected corners; view angles in degrees if requested.
std::vector<MarkerObservation> SelectVisible(const Camera& cam, const std::vector<Candidate>& cands,
                                             std::vector<double>* view_angle_deg);
// Overwrites the pixels of `img` (CV_32F) covered by candidates with area-averaged samples.
void DrawMarkers(const RayGrid& rays, const std::vector<Candidate>& cands,
                 const std::vector<std::vector<MarkerBitmap>>& bits, const RenderOptions& opt,
                 cv::Mat* img);

}  // namespace mct::sim
