// Whether a solution sits in the IPPE basins its detections prefer one by one. Each detection's
// 4 corners are fitted alone (Levenberg-Marquardt on the marker's 6-dof pose in its camera) from
// the solution's pose of the marker and from each of its own IPPE solutions: a detection "prefers
// another basin" when the fit from the solution ends above its best. Small or far markers make
// many detections ambiguous, but their noise only tips a minority to the other basin (right
// solutions: 1-10 % of detections; caliscope and TagSLAM real recordings 1.4 % and 0.02 %); a
// mirrored optimum, consistent over the rig and fitting at ~2x the noise, contradicts most of its
// detections (paper-r1.3 rendered without supersampling, seed 2: 62 %, scale 58 % off).
#pragma once

#include <vector>

#include "core/geometry/camera.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/state.h"

namespace mct::mapping {

// Sum of squared corner residuals (px^2) of d's corners at the best pose reached from `pose`
// (camera_from_marker); +inf if a corner does not project. A single small marker's cost is far
// from quadratic along its mirror ambiguity, where plain Gauss-Newton overshoots: hence LM.
double FitMarkerAlone(const Camera& camera, const Detection& d, Rigid3d pose);

struct BasinCheckOptions {
  // Two fits reached the same minimum when their costs differ by less than this fraction.
  double same_minimum_fraction = 0.01;
  // A detection prefers one basin decisively when the other's cost is higher by more than this
  // log-likelihood ratio (cost difference / 2 sigma^2, sigma the corner noise per axis): e^2.
  double decisive_log_ratio = 2.0;
  // Judged: every k-th detection, at most this many (3 fits, ~0.1 ms, each on one core; a vote,
  // not a fit: 1000 decide a majority to +-3 %; 3000 cost 11 % of a 1200-set recalibration).
  int max_detections = 1000;
  int threads = 1;  // mapping::ResolveThreads's convention (0: one per core); same result on any
};

struct BasinCheckSummary {
  int detections = 0;        // mapped detections of posed frames with a finite fit
  int for_solution = 0;      // ... whose own fits decisively prefer the solution's basin
  int against_solution = 0;  // ... decisively prefer another basin
  // Against over all judged: a mirrored optimum has a majority of its decisive detections
  // against it; a right one a few (noise), however ambiguous the rest.
  double against_fraction() const {
    return detections > 0 ? double(against_solution) / detections : 0.0;
  }
  bool Contradicted(double min_fraction) const {
    return against_solution > for_solution && against_fraction() > min_fraction;
  }
};

// own_fits: the judged detections' fits from their own IPPE solutions (independent of the solution:
// computed and stored when not sized for hyps, reused otherwise). Detections not mapped or of
// frames not posed are not judged.
BasinCheckSummary CheckBasins(const HypothesisSet& hyps, const MapState& st,
                              const BasinCheckOptions& options, std::vector<double>* own_fits);

}  // namespace mct::mapping
