#include "tools/install_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "core/base/printable_text.h"

namespace mct::tools {
namespace {

constexpr double kSigmas = 3.0;  // "within 3 sigma" of the difference of two calibrations
constexpr double kDeg = 180.0 / M_PI;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double Focal(const Camera& c) { return 0.5 * (c.fx() + c.fy()); }

const char* Word(bool agrees) { return agrees ? "kept " : "moved"; }

}  // namespace

InstallTolerances TolerancesFromCertificate(const DetectionSession& session,
                                            const MapperResult& result, const Certificate& cert) {
  const Calibration& cal = result.calibration;
  std::map<int64_t, Rigid3d> rig_from_object;
  for (const TrajectoryRow& r : result.trajectory) rig_from_object[r.frame] = r.rig_from_object;
  std::map<std::string, double> noise;
  for (const CertificateEntry& e : cert.cameras) noise[e.id] = e.noise_px;
  // Distances camera -> marker centre over every detection of a posed frame.
  std::map<std::string, std::vector<double>> cam_depth;
  std::map<int, std::vector<double>> marker_depth, marker_focal;
  const RigidObject* object = cal.objects.empty() ? nullptr : &cal.objects.front();
  for (const FrameSet& f : session.frames) {
    auto pose = rig_from_object.find(f.frame);
    if (pose == rig_from_object.end() || !object) continue;
    for (size_t c = 0; c < f.cameras.size() && c < session.cameras.size(); ++c) {
      const int k = cal.CameraIndex(session.cameras[c].id);
      if (k < 0) continue;
      const Rigid3d camera_from_object = cal.cameras[k].rig_from_camera.Inverse() * pose->second;
      for (const MarkerObservation& m : f.cameras[c]) {
        const MarkerPlacement* p = object->Find(m.id);
        if (!p) continue;
        const double z = (camera_from_object * p->object_from_marker.translation).norm();
        cam_depth[session.cameras[c].id].push_back(z);
        marker_depth[m.id].push_back(z);
        marker_focal[m.id].push_back(Focal(cal.cameras[k].camera));
      }
    }
  }
  InstallTolerances t;
  const double spread = kSigmas * std::sqrt(2.0);
  for (const CalibratedCamera& c : cal.cameras) {
    const double sigma =
        noise.count(c.camera.id) && noise[c.camera.id] > 0.0 ? noise[c.camera.id] : cert.noise_px;
    const double depth = Median(cam_depth[c.camera.id]);
    if (!(sigma > 0.0) || !(depth > 0.0)) continue;  // the options' defaults
    const double rot = spread * sigma / Focal(c.camera);
    t.cameras.per_item[c.camera.id] = {rot * depth, rot};
  }
  if (object)
    for (const MarkerPlacement& m : object->markers) {
      const double depth = Median(marker_depth[m.id]), f = Median(marker_focal[m.id]);
      if (!(cert.noise_px > 0.0) || !(depth > 0.0) || !(f > 0.0)) continue;
      const double pos = spread * cert.noise_px * depth / f;
      t.markers.per_item[std::to_string(m.id)] = {pos, pos / (0.5 * m.size)};
    }
  return t;
}

Result<KeptFrame> KeepFrame(const Calibration& installed, const InstallTolerances& tolerances,
                            const KeepFrameOptions& options, MapperResult* result) {
  KeptFrame k;
  Calibration& cal = result->calibration;
  NamedPoses prev, cur;
  for (const auto& c : installed.cameras) prev.emplace_back(c.camera.id, c.rig_from_camera);
  for (const auto& c : cal.cameras) cur.emplace_back(c.camera.id, c.rig_from_camera);
  FrameAlignmentOptions o = tolerances.cameras;
  o.align_on = options.align_on;
  k.cameras = AlignFrames(prev, cur, o);
  auto ids = [](const FrameAlignment& a, bool agreeing) {
    std::string s;
    for (const auto& i : a.items)
      if (i.agrees == agreeing) s += (s.empty() ? "" : ", ") + PrintableText(i.id);
    return s.empty() ? std::string("none") : s;
  };
  if (!options.new_frame && !k.cameras.Usable()) {
    std::string why;
    switch (k.cameras.consensus) {
      case Consensus::kEmpty:
        why = options.align_on.empty() ? "no camera of the installed calibration is in the new one"
                                       : "none of the --align-on cameras is in both calibrations";
        break;
      case Consensus::kSingle:
        why = "only one camera is in both calibrations: nothing tells whether it moved";
        break;
      case Consensus::kNone:
        why =
            "no two cameras agree on where the installed rig frame is (each moved, or the "
            "recalibration is poor)";
        break;
      case Consensus::kAmbiguous:
        why = "two sets of " + std::to_string(k.cameras.agreeing) +
              " cameras each agree among themselves but not with each other (" +
              ids(k.cameras, true) + " vs " + ids(k.cameras, false) +
              "): nothing tells which set moved";
        break;
      default:
        break;
    }
    return MakeError("cannot keep the installed rig frame: " + why +
                     "; --align-on CAM,CAM names the cameras that did not move, --new-frame "
                     "installs in the new calibration's own frame (poses will not be comparable)");
  }
  CalibrationComparison& cmp = k.comparison;
  if (!options.new_frame) {
    const Rigid3d previous_from_current = k.cameras.current_from_previous.Inverse();
    for (auto& c : cal.cameras) c.rig_from_camera = previous_from_current * c.rig_from_camera;
    for (auto& r : result->trajectory)
      r.rig_from_object = previous_from_current * r.rig_from_object;
    cal.rig_frame_kept = true;
    if (cal.CameraIndex(installed.reference_camera) >= 0)
      cal.reference_camera = installed.reference_camera;
    k.aligned = true;
    // Re-align (now nearly the identity) so that the comparison is of what gets installed.
    NamedPoses now;
    for (const auto& c : cal.cameras) now.emplace_back(c.camera.id, c.rig_from_camera);
    FrameAlignment again = AlignFrames(prev, now, o);
    again.consensus = k.cameras.consensus;
    k.cameras = again;
  }
  cmp = CompareCalibrations(installed, cal, o, tolerances.markers);
  return k;
}

void PrintComparison(const KeptFrame& k, const InstallTolerances& tolerances) {
  const FrameAlignment& a = k.cameras;
  std::printf("cameras against the installed calibration (%s frame, aligned on %d of %zu: %s):\n",
              k.aligned ? "its" : "NEW", a.agreeing, a.items.size(), ConsensusName(a.consensus));
  for (const AlignedItem& i : a.items)
    std::printf("  %-10s %s %.2f mm, %.3f deg  (tolerance %.2f mm, %.3f deg)\n",
                PrintableText(i.id).c_str(), Word(i.agrees), i.aligned_translation_m * 1e3,
                i.aligned_rotation_rad * kDeg, i.tolerance.translation_m * 1e3,
                i.tolerance.rotation_rad * kDeg);
  for (const auto& id : a.only_current)
    std::printf("  %-10s new camera\n", PrintableText(id).c_str());
  for (const auto& id : a.only_previous)
    std::printf("  %-10s not in the new calibration (dropped)\n", PrintableText(id).c_str());
  if (a.consensus == Consensus::kUnique && a.agreeing == 2)
    std::printf(
        "note: the frame rests on 2 cameras that agree; had one of them moved, nothing could "
        "tell which (it would have been refused)\n");
  for (const AlignedItem& i : a.items)
    if (!i.agrees)
      std::printf("%s moved %.1f mm, %.2f deg\n", PrintableText(i.id).c_str(),
                  i.aligned_translation_m * 1e3, i.aligned_rotation_rad * kDeg);
  for (const auto& [object, f] : k.comparison.objects) {
    int moved = 0;
    for (const FrameChange& c : f.items) moved += c.in_alignment ? 0 : 1;
    std::printf("object %s: %zu markers in both, %d moved on the object (%s)\n",
                PrintableText(object).c_str(), f.items.size(), moved, ConsensusName(f.consensus));
    for (const FrameChange& c : f.items) {
      auto tol = tolerances.markers.per_item.find(c.id);
      const FrameTolerance t =
          tol == tolerances.markers.per_item.end() ? tolerances.markers.tolerance : tol->second;
      std::printf("  marker %-4s %s %.2f mm, %.3f deg  (tolerance %.2f mm, %.3f deg)\n",
                  c.id.c_str(), Word(c.in_alignment), c.aligned_translation_m * 1e3,
                  c.aligned_rotation_rad * kDeg, t.translation_m * 1e3, t.rotation_rad * kDeg);
    }
    for (const auto& id : f.only_current) std::printf("  marker %-4s new\n", id.c_str());
    for (const auto& id : f.only_previous) std::printf("  marker %-4s gone\n", id.c_str());
  }
}

}  // namespace mct::tools
