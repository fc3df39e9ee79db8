// The JSON the report page draws from. Every number is in the project's units (m, px, rad
// converted to deg only where the name says so); poses as {q: [w,x,y,z], t: [x,y,z]}.
#include "tools/report_data.h"

#include <cmath>
#include <map>

#include "core/geometry/camera.h"

namespace mct::tools {

using Json = nlohmann::ordered_json;

bool HtmlReportOptions::Check(std::string* why) const {
  if (!residuals.Check(why)) return false;
  if (max_trajectory_points < 2) {
    *why = "max_trajectory_points must be >= 2";
    return false;
  }
  if (!(moved_translation_m > 0.0) || !(moved_rotation_deg > 0.0)) {
    *why = "the moved limits must be > 0";
    return false;
  }
  return true;
}

namespace {

constexpr double kDeg = 180.0 / M_PI;

Json Pose(const Rigid3d& p) {
  const Eigen::Quaterniond q = CanonicalQuaternion(p.rotation);
  return {{"q", {q.w(), q.x(), q.y(), q.z()}},
          {"t", {p.translation.x(), p.translation.y(), p.translation.z()}}};
}

// JSON has no NaN: an unknown number (e.g. rms_px "nan") becomes null.
Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json CalibrationJson(const Calibration& cal) {
  Json j{{"reference_camera", cal.reference_camera},
         {"cameras", Json::array()},
         {"objects", Json::array()}};
  for (const auto& c : cal.cameras) {
    const Camera& k = c.camera;
    Json dist = Json::array();
    for (int i = 0; i < NumDistortionParams(k.model); ++i) dist.push_back(k.params[4 + i]);
    j["cameras"].push_back({{"id", k.id},
                            {"width", k.width},
                            {"height", k.height},
                            {"model", std::string(CameraModelName(k.model))},
                            {"K", {k.fx(), k.fy(), k.cx(), k.cy()}},
                            {"dist", dist},
                            {"rig_from_camera", Pose(c.rig_from_camera)}});
  }
  for (const auto& o : cal.objects) {
    Json markers = Json::array();
    for (const auto& m : o.markers)
      markers.push_back(
          {{"id", m.id}, {"size", m.size}, {"object_from_marker", Pose(m.object_from_marker)}});
    j["objects"].push_back(
        {{"id", o.id}, {"reference_marker", o.reference_marker}, {"markers", markers}});
  }
  return j;
}

// Per object: every k-th row (k chosen so that at most `max_points` remain), columns as arrays.
Json TrajectoryJson(const std::vector<TrajectoryRow>& rows, size_t max_points) {
  std::map<std::string, std::vector<const TrajectoryRow*>> by_object;
  for (const auto& r : rows) by_object[r.object].push_back(&r);
  Json objects = Json::object();
  for (const auto& [id, list] : by_object) {
    const size_t stride = (list.size() + max_points - 1) / max_points;
    Json o{{"rows", list.size()},      {"stride", stride},        {"frame", Json::array()},
           {"t_ns", Json::array()},    {"pose", Json::array()},   {"rms_px", Json::array()},
           {"cameras", Json::array()}, {"markers", Json::array()}};
    for (size_t i = 0; i < list.size(); i += stride) {
      const TrajectoryRow& r = *list[i];
      o["frame"].push_back(r.frame);
      o["t_ns"].push_back(r.t_ns);
      o["pose"].push_back(Pose(r.rig_from_object));
      o["rms_px"].push_back(Num(r.rms_px));
      o["cameras"].push_back(r.cameras);
      o["markers"].push_back(r.markers);
    }
    objects[id] = o;
  }
  return {{"rows", rows.size()}, {"objects", objects}};
}

Json StatsJson(const PixelErrorStats& s) {
  return {{"count", s.count},
          {"median_px", s.median_px},
          {"p90_px", s.p90_px},
          {"mean_px", s.mean_px},
          {"max_px", s.max_px}};
}

Json ResidualsJson(const ResidualReport& r) {
  Json cams = Json::array();
  for (const auto& c : r.cameras) {
    Json mean = Json::array();
    for (const auto& v : c.map_mean) mean.push_back({v.x(), v.y()});
    cams.push_back({{"id", c.id},
                    {"width", c.width},
                    {"height", c.height},
                    {"stats", StatsJson(c.stats)},
                    {"histogram", c.histogram},
                    {"overflow", c.overflow},
                    {"map_columns", c.map_columns},
                    {"map_rows", c.map_rows},
                    {"map_cell_px", c.map_cell_px},
                    {"map_count", c.map_count},
                    {"map_mean_px", c.map_mean_px},
                    {"map_mean", mean}});
  }
  return {{"histogram_max_px", r.histogram_max_px},
          {"cameras", cams},
          {"covisibility", r.covisibility},
          {"trajectory_rows", r.trajectory_rows},
          {"rows_matched", r.rows_matched},
          {"detections", r.detections},
          {"detections_used", r.detections_used},
          {"detections_unmapped", r.detections_unmapped},
          {"detections_unposed", r.detections_unposed},
          {"corners_not_projected", r.corners_not_projected},
          {"cameras_not_calibrated", r.cameras_not_calibrated}};
}

Json FramesJson(const FramesComparison& f) {
  Json items = Json::array();
  for (const auto& c : f.items)
    items.push_back({{"id", c.id},
                     {"written_mm", c.written_translation_m * 1e3},
                     {"written_deg", c.written_rotation_rad * kDeg},
                     {"aligned_mm", c.aligned_translation_m * 1e3},
                     {"aligned_deg", c.aligned_rotation_rad * kDeg},
                     {"in_alignment", c.in_alignment}});
  return {{"items", items},
          {"only_previous", f.only_previous},
          {"only_current", f.only_current},
          {"current_from_previous", Pose(f.current_from_previous)},
          {"lever_m", f.lever_m}};
}

Json ComparisonJson(const CalibrationComparison& c) {
  Json intr = Json::array();
  for (const auto& i : c.intrinsics)
    intr.push_back({{"id", i.id},
                    {"same_model", i.same_model},
                    {"fx", i.fx},
                    {"fy", i.fy},
                    {"cx", i.cx},
                    {"cy", i.cy}});
  Json objects = Json::array();
  for (const auto& [id, f] : c.objects) objects.push_back({{"id", id}, {"markers", FramesJson(f)}});
  return {{"cameras", FramesJson(c.cameras)}, {"intrinsics", intr}, {"objects", objects}};
}

}  // namespace

Json AccuracyJson(const AccuracySummary& s) {
  return {{"cameras", s.cameras},
          {"camera_translation_mm", s.camera_translation_mm},
          {"camera_rotation_deg", s.camera_rotation_deg},
          {"markers", s.markers},
          {"configuration_mm", s.configuration_mm},
          {"scale_error", s.scale_error},
          {"frames", s.frames},
          {"object_translation_mm", s.object_translation_mm},
          {"object_rotation_deg", s.object_rotation_deg},
          {"object_translation_median_mm", s.object_translation_median_mm},
          {"object_rotation_median_deg", s.object_rotation_median_deg},
          {"object_rotation_max_deg", s.object_rotation_max_deg},
          {"object_rotation_over_1deg", s.object_rotation_over_1deg},
          {"object_translation_direct_mm", s.object_translation_direct_mm},
          {"object_rotation_direct_deg", s.object_rotation_direct_deg}};
}

Json ReportData(const HtmlReportInputs& in, const HtmlReportOptions& o) {
  Json j;
  j["format"] = "mctrack-report-data";
  j["version"] = 1;
  j["calibration_dir"] = in.calibration_dir;
  j["calibration"] = CalibrationJson(in.calibration);
  j["trajectory"] = TrajectoryJson(in.trajectory, o.max_trajectory_points);
  j["summary"] = in.summary;
  j["session"] = in.session_path;
  j["residuals"] = in.residuals ? ResidualsJson(*in.residuals) : Json(nullptr);
  j["previous"] = in.previous_path;
  j["comparison"] = in.comparison ? ComparisonJson(*in.comparison) : Json(nullptr);
  j["moved_limits"] = {{"mm", o.moved_translation_m * 1e3}, {"deg", o.moved_rotation_deg}};
  j["accuracy"] = in.accuracy ? AccuracyJson(*in.accuracy) : Json(nullptr);
  j["object_accuracy"] = Json::array();
  for (const auto& [id, a] : in.object_accuracy)
    j["object_accuracy"].push_back({{"object", id}, {"accuracy", AccuracyJson(a)}});
  j["notes"] = in.notes;
  return j;
}

}  // namespace mct::tools
