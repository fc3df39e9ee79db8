// Detection over a layout-A image folder (frames in parallel, one detector per thread), shared
// by `mctrack detect` and `mctrack recalibrate DIR`.
#pragma once

#include <map>
#include <string>

#include "core/base/result.h"
#include "core/markers/detection.h"
#include "core/markers/detector.h"
#include "core/markers/response.h"

namespace mct::tools {

// Offline detection's detector: the tracking one with the candidates OpenCV fails to decode read
// again (rescue_rejected: issue 9's recall) and the whole-marker model fit on, its PSF's shape
// and elongation fitted too (scale-true corners under blur, defocus, sharpening and motion blur,
// ~70 ms per marker single-threaded; docs/benchmarks.md). The tracking service keeps the edge lines
// alone (cost).
inline MarkerDetectorOptions OfflineDetectorOptions() {
  MarkerDetectorOptions o;
  o.rescue_rejected = true;
  o.model_fit = true;
  o.model.psf_shape = true;
  o.model.psf_oriented = true;
  return o;
}

struct DetectFolderOptions {
  MarkerDetectorOptions detector = OfflineDetectorOptions();
  double marker_size = 0.0;
  std::map<int, double> marker_sizes;
  int threads = 0;  // 0: all cores
  // Per camera in folder order: its response, linear = 255 (recorded / 255)^response_gamma;
  // its images are linearised so (ResponseLut8, 8 bit) before detection. Empty: all 1; one
  // value: every camera. With
  // estimate_response: ignored, a first pass estimates each camera's (ResponseEstimator, every
  // marker of every frame) and the frames are detected again with it.
  std::vector<double> response_gamma;
  bool estimate_response = false;
  ResponseEstimateOptions response;
  // By camera id (`recalibrate --install`: the installed calibration's, install_response.h):
  // the response of a camera that response_gamma and estimate_response leave without one (none
  // given, or its estimate failed); its images are detected with it.
  std::map<std::string, double> installed_response_gamma;
};

// The session's response_gamma is the one each camera was detected with (empty if all 1).
// estimates: with estimate_response, each camera's estimate (one per camera). kept: the ids
// detected with their installed_response_gamma.
Result<DetectionSession> DetectImageFolder(
    const std::string& dir, const DetectFolderOptions& options,
    std::vector<ResponseEstimateSummary>* estimates = nullptr,
    std::vector<std::string>* kept = nullptr);

// --response-gamma of detect and recalibrate: "auto" (estimate_response), G (every camera) or
// G0,G1,... (per camera in folder order), each in [0.2, 5]; empty: linear.
Status ParseResponseGamma(const std::string& text, DetectFolderOptions* o);
// One line per camera of DetectImageFolder's estimates (none without estimate_response).
void PrintResponseEstimates(const DetectionSession& session,
                            const std::vector<ResponseEstimateSummary>& estimates);

// "17:0.025,18:0.03" -> {17: 0.025, 18: 0.03}
Result<std::map<int, double>> ParseMarkerSizes(const std::string& text);

}  // namespace mct::tools
