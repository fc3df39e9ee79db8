// Marker observations and a recorded session of synchronised frame sets (input format B).
// Corners are raw (distorted) pixels, order c0..c3 as in core/geometry/calibration.h.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/camera.h"

namespace mct {

struct MarkerObservation {
  int id = -1;
  std::array<Eigen::Vector2d, 4> corners;
};

struct FrameSet {
  int64_t frame = 0;
  int64_t t_ns = 0;
  // cameras[i] = detections of DetectionSession::cameras[i] (empty if none / not reported).
  std::vector<std::vector<MarkerObservation>> cameras;
};

struct DetectionSession {
  std::string dictionary;              // OpenCV predefined name, e.g. "ARUCO_4X4_50"
  double marker_size = 0.0;            // default side length, m
  std::map<int, double> marker_sizes;  // per-id overrides, m
  std::vector<Camera> cameras;
  // Per camera, the response its corners were detected with (EdgeLineOptions::response_gamma,
  // estimated by `mctrack detect --response-gamma auto`); empty: all 1 (linear, as recorded).
  std::vector<double> response_gamma;
  std::vector<FrameSet> frames;

  double MarkerSize(int id) const {
    auto it = marker_sizes.find(id);
    return it == marker_sizes.end() ? marker_size : it->second;
  }
  double ResponseGamma(size_t camera) const {
    return camera < response_gamma.size() ? response_gamma[camera] : 1.0;
  }
};

}  // namespace mct
