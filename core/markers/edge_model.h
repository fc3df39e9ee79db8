// Internals of the edge-line corner estimator (edge_refine.cc) shared with its blur model of
// small-module markers (edge_model.cc). Not a public API: names may change with the estimator.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "core/markers/edge_refine.h"

namespace mct::edge_internal {

// edge_refine.cc
// Sub-sample position (in steps) where the profile v rises through thr, nearest to the
// steepest rise among samples [lo, hi].
bool LocateHalfLevel(const float* v, int lo, int hi, float thr, double* pos);
// Whether the sample at fraction u along side `side` has border-coloured inner neighbours
// within +-guard (fraction) along the side.
bool CleanSample(const MarkerBits& bits, int side, double u, double guard);
float Median(std::vector<float>& v);  // reorders v

// edge_model.cc: the blur model (see there).
double EstimateSigma(EdgeLineScratch& sc, unsigned side_mask, int m, double step);
bool ModelOffsets(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                  unsigned side_mask, const EdgeLineOptions& o, int m, EdgeLineScratch* sc);
int MarkClearSamples(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                     unsigned side_mask, double sigma, double W, EdgeLineScratch* sc);
int WidestSide(const std::array<Eigen::Vector2d, 4>& c);
unsigned WideSides(const std::array<Eigen::Vector2d, 4>& c);

}  // namespace mct::edge_internal
