#include "core/mapping/measured_scale.h"

#include <cmath>
#include <cstdlib>

namespace mct {
namespace {

bool ParseInt(const std::string& s, int* v) {
  if (s.empty() || s.size() > 9) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  *v = std::atoi(s.c_str());
  return true;
}

}  // namespace

Result<MeasuredLength> ParseMeasuredLength(const std::string& text) {
  const auto bad = [&text](const std::string& why) {
    return MakeError("--measured '" + text + "': " + why +
                     " (want A-B:metres between marker centres, or A:metres for a marker side)");
  };
  const size_t colon = text.find(':');
  if (colon == std::string::npos) return bad("no ':'");
  MeasuredLength m;
  m.text = text;
  const std::string ids = text.substr(0, colon), len = text.substr(colon + 1);
  char* end = nullptr;
  m.metres = std::strtod(len.c_str(), &end);
  if (len.empty() || *end != '\0' || !std::isfinite(m.metres) || !(m.metres > 0.0))
    return bad("the length must be a number > 0 (metres)");
  const size_t dash = ids.find('-');
  if (dash == std::string::npos) {
    if (!ParseInt(ids, &m.marker_a)) return bad("bad marker id");
  } else if (!ParseInt(ids.substr(0, dash), &m.marker_a) ||
             !ParseInt(ids.substr(dash + 1), &m.marker_b)) {
    return bad("bad marker id");
  } else if (m.marker_a == m.marker_b) {
    return bad("two different markers are needed");
  }
  return m;
}

Result<MeasuredScaleSummary> ApplyMeasuredScale(const MeasuredLength& measured,
                                                MapperResult* result) {
  if (result->calibration.objects.size() != 1) return MakeError("the result must hold one object");
  RigidObject& object = result->calibration.objects[0];
  const MarkerPlacement* a = object.Find(measured.marker_a);
  const MarkerPlacement* b = measured.marker_b >= 0 ? object.Find(measured.marker_b) : nullptr;
  if (!a || (measured.marker_b >= 0 && !b))
    return MakeError("--measured " + measured.text + ": marker " +
                     std::to_string(!a ? measured.marker_a : measured.marker_b) +
                     " is not in the calibration");
  MeasuredScaleSummary s;
  s.measured = measured;
  s.estimated_m =
      b ? (a->object_from_marker.translation - b->object_from_marker.translation).norm() : a->size;
  if (!(s.estimated_m > 0.0)) return MakeError("--measured " + measured.text + ": zero length");
  s.scale = measured.metres / s.estimated_m;
  for (MarkerPlacement& m : object.markers) {
    m.size *= s.scale;
    m.object_from_marker.translation *= s.scale;
  }
  for (CalibratedCamera& c : result->calibration.cameras) c.rig_from_camera.translation *= s.scale;
  for (TrajectoryRow& r : result->trajectory) r.rig_from_object.translation *= s.scale;
  return s;
}

}  // namespace mct
