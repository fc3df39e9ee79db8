#include "tools/install_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>

#include "core/base/printable_text.h"
#include "core/geometry/pose_information.h"

namespace mct::tools {
namespace {

constexpr double kDeg = 180.0 / M_PI;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double Focal(const Camera& c) { return 0.5 * (c.fx() + c.fy()); }

const char* Word(bool agrees) { return agrees ? "kept " : "moved"; }

// A camera's tolerances from the marker centres it saw (in its frame) and the angle `angle` its
// pose is known to (3 sqrt(2) sigma / f). The point it looks at: Z (the median distance) along its
// line of sight (the mean direction of what it saw). That point's position in its frame: laterally
// Z angle; in depth b Z more (the size bias). Its turns show through the spread of what it saw:
// about its line of sight through their lateral spread w (angle Z / w), across it (a turn about the
// point it looks at, with the lateral shift that keeps that point in place) only through their
// spread in depth dz (angle Z / dz); never less than angle.
std::optional<FrameTolerance> CameraTolerance(const std::vector<Eigen::Vector3d>& seen,
                                              double angle, const ToleranceOptions& options) {
  if (seen.empty() || !(angle > 0.0)) return std::nullopt;
  std::vector<double> distance;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : seen) {
    distance.push_back(v.norm());
    sum += v.normalized();
  }
  const double z = Median(distance);
  if (!(z > 0.0) || !(sum.norm() > 1e-9)) return std::nullopt;
  const Eigen::Vector3d axis = sum.normalized();
  double mean = 0.0, mean2 = 0.0, lateral2 = 0.0;
  for (const Eigen::Vector3d& v : seen) {
    const double d = v.dot(axis);
    mean += d;
    mean2 += d * d;
    lateral2 += (v - d * axis).squaredNorm();
  }
  const double n = static_cast<double>(seen.size());
  mean /= n;
  const double dz = std::sqrt(std::max(0.0, mean2 / n - mean * mean));
  const double w = std::sqrt(lateral2 / n);
  auto lever = [&](double spread) { return spread > z ? 1.0 : spread > 0.0 ? z / spread : 1.0; };
  FrameTolerance t;
  t.translation_m = angle * z;
  t.along_axis_m = angle * z + options.size_bias * z;
  t.rotation_rad = angle * lever(w);
  t.tilt_rad = angle * lever(dz);
  t.axis = axis;
  t.sight_m = z;
  return t;
}

void PrintCameras(const FrameAlignment& a, const char* frame) {
  std::printf("cameras against the installed calibration (%s, aligned on %d of %zu: %s):\n", frame,
              a.agreeing, a.items.size(), ConsensusName(a.consensus));
  for (const AlignedItem& i : a.items)
    std::printf(
        "  %-10s %s %.2f mm, %.3f deg; what it looks at %.2f mm aside, %+.2f mm nearer, turned "
        "%.3f deg about its line of sight, %.3f across%s  (tolerance %.2f mm aside, %.2f mm "
        "nearer, %.3f deg about, %.3f across)\n",
        PrintableText(i.id).c_str(), Word(i.within), i.aligned_translation_m * 1e3,
        i.aligned_rotation_rad * kDeg, i.aligned_lateral_m * 1e3, i.aligned_along_axis_m * 1e3,
        i.aligned_roll_rad * kDeg, i.aligned_tilt_rad * kDeg,
        a.consensus == Consensus::kGiven && i.agrees ? " (given)" : "",
        i.tolerance.translation_m * 1e3, i.tolerance.AlongAxis() * 1e3,
        i.tolerance.rotation_rad * kDeg, i.tolerance.Tilt() * kDeg);
}

}  // namespace

bool ToleranceOptions::Check(std::string* why) const {
  const bool ok = std::isfinite(sigmas) && sigmas > 0.0 && std::isfinite(size_bias) &&
                  size_bias >= 0.0 && size_bias < 0.1;
  if (!ok && why) *why = "--size-bias-bound must be in [0, 0.1) (a fraction: 0.004 is 0.4 %)";
  return ok;
}

InstallTolerances TolerancesFromCertificate(const DetectionSession& session,
                                            const MapperResult& result, const Certificate& cert,
                                            const ToleranceOptions& options) {
  return TolerancesFromCertificates({{&session, &result, &cert}}, options);
}

InstallTolerances TolerancesFromCertificates(const std::vector<JudgedObject>& objects,
                                             const ToleranceOptions& options) {
  // Per camera: its distances to the marker centres over every object's detections of posed
  // frames (and their sum in its frame: its line of sight), and its corner noise from the
  // certificate of the object it saw most (the noise is the camera's, each object's
  // certificate estimates it from that object's detections).
  std::map<std::string, std::vector<Eigen::Vector3d>> cam_seen;  // marker centres, camera frame
  struct Noise {
    int observations = 0;
    double noise_px = 0.0, fit_rms_px = 0.0;
  };
  std::map<std::string, Noise> noise;
  InstallTolerances t;
  const double spread = options.sigmas * std::sqrt(2.0);
  double fallback_noise = 0.0;
  int fallback_obs = -1;
  if (objects.empty()) return t;
  // Every object's posed frame sets and map, for the cameras' pose covariance.
  const Calibration& rig = objects.front().result->calibration;
  PoseGeometry geometry;
  std::map<int, int> marker_index;  // marker id -> geometry.markers
  for (const JudgedObject& j : objects) {
    const Calibration& cal = j.result->calibration;
    const Certificate& cert = *j.cert;
    std::map<int64_t, Rigid3d> rig_from_object;
    for (const TrajectoryRow& r : j.result->trajectory)
      rig_from_object[r.frame] = r.rig_from_object;
    int obs = 0;
    for (const CertificateEntry& e : cert.cameras) {
      obs += e.fit_observations;
      auto& n = noise[e.id];
      if (e.noise_px > 0.0 && e.fit_observations > n.observations)
        n = {e.fit_observations, e.noise_px, e.fit_rms_px};
    }
    if (cert.noise_px > 0.0 && obs > fallback_obs) {
      fallback_obs = obs;
      fallback_noise = cert.noise_px;
    }
    std::map<int, std::vector<double>> marker_depth, marker_focal;
    const RigidObject* object = cal.objects.empty() ? nullptr : &cal.objects.front();
    if (!object) continue;
    for (const MarkerPlacement& m : object->markers) {
      marker_index[m.id] = static_cast<int>(geometry.markers.size());
      geometry.markers.push_back({m.object_from_marker, m.size, m.id == object->reference_marker});
    }
    const DetectionSession& session = *j.session;
    for (const FrameSet& f : session.frames) {
      auto pose = rig_from_object.find(f.frame);
      if (pose == rig_from_object.end()) continue;
      PoseGeometry::FrameSet posed{pose->second, {}};
      for (size_t c = 0; c < f.cameras.size() && c < session.cameras.size(); ++c) {
        const int k = cal.CameraIndex(session.cameras[c].id);
        if (k < 0) continue;
        const int sensor = rig.CameraIndex(session.cameras[c].id);
        for (const MarkerObservation& m : f.cameras[c])
          if (sensor >= 0 && object->Find(m.id)) posed.seen.push_back({sensor, marker_index[m.id]});
        const Rigid3d camera_from_object = cal.cameras[k].rig_from_camera.Inverse() * pose->second;
        for (const MarkerObservation& m : f.cameras[c]) {
          const MarkerPlacement* p = object->Find(m.id);
          if (!p) continue;
          const Eigen::Vector3d in_camera = camera_from_object * p->object_from_marker.translation;
          const double z = in_camera.norm();
          cam_seen[session.cameras[c].id].push_back(in_camera);
          marker_depth[m.id].push_back(z);
          marker_focal[m.id].push_back(Focal(cal.cameras[k].camera));
        }
      }
      if (!posed.seen.empty()) geometry.frame_sets.push_back(std::move(posed));
    }
    // Marker ids are unique across the objects of a calibration: one map holds them all.
    for (const MarkerPlacement& m : object->markers) {
      const double depth = Median(marker_depth[m.id]), f = Median(marker_focal[m.id]);
      if (!(cert.noise_px > 0.0) || !(depth > 0.0) || !(f > 0.0)) continue;
      const double pos = spread * cert.noise_px * depth / f;
      t.markers.per_item[std::to_string(m.id)] = {pos, pos / (0.5 * m.size)};
    }
  }
  // The noise behind the cameras' pose covariance, per image coordinate: the larger of the
  // certificate's two (2-D RMS per corner, hence / sqrt(2)): its planar fits' estimate, which does
  // not see the errors a marker's pose absorbs (a size bias, a shift: the same for its 4 corners),
  // and the fit's RMS, which shows some of them. And a detection counts as one observation, not
  // four (its corners' information / 4: the noise twice): on the simulated service's recording
  // (the detector's own corners) the unmoved cameras turned across their line of sight 0.8-4.0
  // times the spread that independent corners would give (one calibration against the truth), on
  // exact corners with Gaussian noise (rig3, two calibrations) 0.8-1.6 times
  // (docs/benchmarks.md).
  std::vector<double> sigma;
  for (const CalibratedCamera& c : rig.cameras) {
    const auto n = noise.find(c.camera.id);
    const bool own = n != noise.end() && n->second.noise_px > 0.0;
    sigma.push_back(own ? n->second.noise_px : fallback_noise);
    const double worst = std::max(sigma.back(), own ? n->second.fit_rms_px : 0.0);
    geometry.cameras.push_back({c.rig_from_camera, Focal(c.camera), 2.0 * worst / std::sqrt(2.0)});
  }
  // Each camera with the others held: what an alignment on them leaves of its pose (in the rig's
  // own least-squares frame the point a camera looks at would seem to wander with that frame).
  const auto covariance = CameraPoseCovarianceGivenOthers(geometry);
  for (size_t k = 0; k < rig.cameras.size(); ++k) {
    const CalibratedCamera& c = rig.cameras[k];
    const double angle = spread * sigma[k] / Focal(c.camera);
    auto tol = CameraTolerance(cam_seen[c.camera.id], angle, options);
    if (!tol) continue;  // the options' defaults
    // Its turns, and the point it looks at aside, as far as the data determines them (else the
    // lever rule of CameraTolerance), never below one corner's angle (and that times Z).
    if (covariance)
      *tol = ToleranceFromSpread(*tol, SpreadOf((*covariance)[k], tol->axis, tol->sight_m), spread,
                                 angle);
    t.cameras.per_item[c.camera.id] = *tol;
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
      case Consensus::kMinority:
        why = "only " + std::to_string(k.cameras.agreeing) + " of " +
              std::to_string(k.cameras.items.size()) + " cameras agree (" + ids(k.cameras, true) +
              "); the others would each have moved their own way, which is less likely than "
              "tolerances too tight for this recalibration (try a larger --size-bias-bound)";
        break;
      default:
        break;
    }
    PrintCameras(k.cameras, "NOT aligned, the best alignment found");
    std::fflush(stdout);
    return MakeError("cannot keep the installed rig frame: " + why +
                     "; --align-on CAM,CAM names the cameras that did not move, --new-frame "
                     "installs in the new calibration's own frame (poses will not be comparable)");
  }
  if (!options.new_frame && options.session) {
    std::vector<std::string> unmoved;
    for (const AlignedItem& i : k.cameras.items)
      if (i.agrees) unmoved.push_back(i.id);
    auto t = AlignOnTrajectory(installed, *options.session, *result, unmoved,
                               k.cameras.current_from_previous, &k.trajectory_note);
    if (t) {
      k.cameras.current_from_previous = t->current_from_previous;
      k.trajectory = *t;
    }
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

std::vector<std::string> NameAfterInstalled(const Calibration& installed, MultiObjectResult* r) {
  std::vector<std::string> lines;
  std::set<std::string> taken;
  for (const RigidObject& o : r->result.calibration.objects) taken.insert(o.id);
  for (size_t k = 0; k < r->result.calibration.objects.size(); ++k) {
    RigidObject& o = r->result.calibration.objects[k];
    const RigidObject* best = nullptr;
    size_t best_shared = 0;
    for (const RigidObject& p : installed.objects) {
      size_t shared = 0;
      for (const MarkerPlacement& m : o.markers) shared += p.Find(m.id) ? 1 : 0;
      if (shared > best_shared) best = &p, best_shared = shared;
    }
    if (!best || best->id == o.id || taken.count(best->id)) continue;
    const std::string old = o.id;
    lines.push_back("object " + PrintableText(old) + " is the installed " +
                    PrintableText(best->id) + " (" + std::to_string(best_shared) + " of its " +
                    std::to_string(best->markers.size()) + " markers): named " +
                    PrintableText(best->id));
    taken.erase(old);
    taken.insert(best->id);
    o.id = best->id;
    if (k < r->groups.size()) r->groups[k].id = best->id;
    for (TrajectoryRow& row : r->result.trajectory)
      if (row.object == old) row.object = best->id;
    // The mapper's per-object skip reasons are keyed "object ID: ..." (ViewOfObject reads them).
    std::map<std::string, int> skipped;
    const std::string prefix = "object " + old + ": ";
    for (const auto& [reason, n] : r->result.summary.skipped)
      skipped[reason.rfind(prefix, 0) == 0
                  ? "object " + best->id + ": " + reason.substr(prefix.size())
                  : reason] += n;
    r->result.summary.skipped = skipped;
  }
  return lines;
}

Result<std::vector<std::string>> KeepInstalledObjects(const Calibration& installed,
                                                      Calibration* cal) {
  std::map<int, std::string> owner;  // marker id -> recalibrated object
  for (const RigidObject& o : cal->objects)
    for (const MarkerPlacement& m : o.markers) owner.emplace(m.id, o.id);
  std::vector<RigidObject> kept;
  std::vector<std::string> lines;
  for (const RigidObject& p : installed.objects) {
    const bool recalibrated = std::any_of(cal->objects.begin(), cal->objects.end(),
                                          [&](const RigidObject& o) { return o.id == p.id; });
    if (recalibrated) continue;
    for (const MarkerPlacement& m : p.markers)
      if (auto it = owner.find(m.id); it != owner.end())
        return MakeError("marker " + std::to_string(m.id) + " is on both " +
                         PrintableText(it->second) + " (recalibrated) and " + PrintableText(p.id) +
                         " (installed, not in this recalibration): a marker on two objects makes "
                         "every detection of it ambiguous; name the object " +
                         PrintableText(p.id) + " in --objects if it is the same tool");
    kept.push_back(p);
    lines.push_back("object " + PrintableText(p.id) + " (" + std::to_string(p.markers.size()) +
                    " markers) is not in this recalibration: kept as installed");
  }
  for (RigidObject& o : kept) cal->objects.push_back(std::move(o));
  return lines;
}

void PrintComparison(const KeptFrame& k, const InstallTolerances& tolerances) {
  const FrameAlignment& a = k.cameras;
  PrintCameras(a, k.aligned ? "its frame" : "NEW frame");
  if (k.trajectory)
    std::printf(
        "world frame kept on the object's poses: %d frame sets posed by the unmoved installed "
        "cameras, %d marker corners, RMS %.3f mm; %.3f mm, %.4f deg from the cameras' alignment "
        "in the tracking volume\n",
        k.trajectory->frame_sets, k.trajectory->points, k.trajectory->rms_m * 1e3,
        k.trajectory->shift_m * 1e3, k.trajectory->shift_rad * kDeg);
  else if (k.aligned && !k.trajectory_note.empty())
    std::printf("world frame kept on the cameras' alignment (not on the object's poses: %s)\n",
                k.trajectory_note.c_str());
  for (const auto& id : a.only_current)
    std::printf("  %-10s new camera\n", PrintableText(id).c_str());
  for (const auto& id : a.only_previous)
    std::printf("  %-10s not in the new calibration (dropped)\n", PrintableText(id).c_str());
  if (a.consensus == Consensus::kUnique && a.agreeing == 2)
    std::printf(
        "note: the frame rests on 2 cameras that agree; had one of them moved, nothing could "
        "tell which (it would have been refused)\n");
  for (const AlignedItem& i : a.items) {
    if (!i.within) {
      std::printf("%s moved %.1f mm, %.2f deg\n", PrintableText(i.id).c_str(),
                  i.aligned_translation_m * 1e3, i.aligned_rotation_rad * kDeg);
      continue;
    }
    std::printf(
        "%s unchanged: %.2f mm, %.3f deg (what it looks at %.2f mm aside, %+.2f mm nearer): "
        "within its tolerance\n",
        PrintableText(i.id).c_str(), i.aligned_translation_m * 1e3, i.aligned_rotation_rad * kDeg,
        i.aligned_lateral_m * 1e3, i.aligned_along_axis_m * 1e3);
  }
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
