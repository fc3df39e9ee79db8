// Scale from a measured length (issue 9 item 5). A printer scales a sheet by 0.1-0.5 %, more
// than the recalibration's accuracy, and the solve takes its metric scale from the nominal marker
// sides. A length measured on the object (calipers) fixes it: the distance between two marker
// centres ("3-7:0.1203") or one marker's printed side ("7:0.0402"), metres. Reprojection is
// invariant under one scale of every length (marker sides, marker and camera translations,
// object poses), so applying it changes no residual.
#pragma once

#include <string>

#include "core/base/result.h"
#include "core/mapping/mapper.h"

namespace mct {

struct MeasuredLength {
  int marker_a = -1;
  int marker_b = -1;  // -1: the side of marker_a
  double metres = 0.0;
  std::string text;  // as given
};

// "A-B:L" or "A:L"; L > 0 metres.
Result<MeasuredLength> ParseMeasuredLength(const std::string& text);

struct MeasuredScaleSummary {
  MeasuredLength measured;
  double estimated_m = 0.0;  // the same length in the result before scaling
  double scale = 1.0;        // measured / estimated, applied to every length
};

// Scales *result (calibration, marker sizes, trajectory) so that the measured length holds.
// Fails when a named marker is not in the result.
Result<MeasuredScaleSummary> ApplyMeasuredScale(const MeasuredLength& measured,
                                                MapperResult* result);

}  // namespace mct
