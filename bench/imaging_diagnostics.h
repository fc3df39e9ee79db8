// bench_imaging's diagnostic sweeps "markers" and "synth" (bench/bench_imaging.cc's usage), and
// the environment switches they and the sweep share. A diagnostic, not a benchmark: it prints
// CSV / tables for finding what carries a corner bias.
#pragma once

#include <vector>

#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "core/markers/edge_refine.h"

namespace mct::bench {

// MCT_RESCUE_REJECTED=1: the detector's rescue of rejected candidates (off by default).
bool RescueRejected();
// MCT_RESCUE_CLEAR=1: MarkerDetectorOptions::rescue_clear (off by default).
bool RescueClear();
bool ModelFit();                            // MCT_MODEL_FIT=1: MarkerDetectorOptions::model_fit
double Mean(const std::vector<double>& v);  // NAN when empty

// Stages of the edge-line estimator switched off by environment variables (see the .cc).
void DiagnosticOptions(EdgeLineOptions* e);
// MCT_OUTLIER_PX=X: a detected marker whose worst corner is more than X px from the truth is
// looked into (ReportOutlier); 0 when unset.
double OutlierPx();
// Prints on stderr one line for such a marker: its size, view angle and error, the edge-line
// corners' error (model fit off), and the model fit's summary started from them and from the
// true corners (a wrong basin or a wrong model?). detector_options: the sweep's.
void ReportOutlier(const char* variant, int camera_index, int frame, const cv::Mat& image,
                   const Camera& camera, const MarkerDetectorOptions& detector_options,
                   const MarkerObservation& hit, const std::array<Eigen::Vector2d, 4>& truth,
                   double side_px, double view_deg);
// sweep "markers": one CSV line per detected marker and side.
void DumpMarkers(const sim::Scene& scene, bool tone_fix);
// sweep "synth": single tilted synthetic markers by tilt and size.
void SynthSweep(double sigma, double margin, int background);

}  // namespace mct::bench
