// Renders 8-bit images of a scene: each marker warped through the exact plane-to-image mapping
// at supersampled resolution (rays from the camera model, so distortion is exact), z-buffered
// against other markers, back faces culled, then blur and noise. Ground truth corners are the
// exact projections of the marker corners.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/sim/scene.h"
#include "core/markers/detection.h"

namespace mct::sim {

struct RenderedView {
  cv::Mat image;  // CV_8UC1, camera width x height
  // Markers drawn in this view (front-facing, in front of the camera, at least partly visible,
  // all four corners inside the image and not occluded) with their exact projected corners.
  std::vector<MarkerObservation> visible;
  std::vector<double> view_angle_deg;  // per visible marker, angle between normal and view ray
};

class Renderer {
 public:
  explicit Renderer(const Scene& scene);  // precomputes per-camera ray grids and marker bitmaps
  ~Renderer();
  // Deterministic given (scene.seed, frame, camera). The scene is shown at FrameTimeS(frame) +
  // time_offset_ns (a free-running camera whose exposures are off the frame grid); the noise
  // pattern depends on the frame only.
  RenderedView Render(int camera_index, int frame, int64_t time_offset_ns = 0) const;
  // Exact visible corners without rendering the image (fast; the same visibility rules).
  std::vector<MarkerObservation> VisibleCorners(int camera_index, int frame,
                                                std::vector<double>* view_angle_deg = nullptr,
                                                int64_t time_offset_ns = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mct::sim
