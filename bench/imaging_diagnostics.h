// bench_imaging's diagnostic sweeps "markers" and "synth" (bench/bench_imaging.cc's usage), and
// the environment switches they and the sweep share. A diagnostic, not a benchmark: it prints
// CSV / tables for finding what carries a corner bias.
#pragma once

#include <vector>

#include "capture/sim/scene.h"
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
// sweep "markers": one CSV line per detected marker and side.
void DumpMarkers(const sim::Scene& scene, bool tone_fix);
// sweep "synth": single tilted synthetic markers by tilt and size.
void SynthSweep(double sigma, double margin, int background);

}  // namespace mct::bench
