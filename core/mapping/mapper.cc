// RunMapper: hypotheses -> marker map -> rig -> frame poses -> bundle adjustment -> reports.
// Everything iterates ordered containers and seeded samples; the work around the bundle
// adjustment runs on geometry_threads item by item and is reduced in order (parallel.h), the
// bundle adjustment on one thread by default, so the same session gives the same result bit for
// bit.
#include "core/mapping/mapper.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include "core/mapping/basin_check.h"
#include "core/mapping/bundle.h"
#include "core/mapping/certificate_internal.h"
#include "core/mapping/frame_check.h"
#include "core/mapping/frame_poses.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/initializer.h"
#include "core/mapping/map_refine.h"
#include "core/mapping/parallel.h"
#include "core/mapping/state.h"

namespace mct {
namespace {

using mapping::Detection;
using mapping::HypothesisSet;
using mapping::MapState;

// Resection passes between the initial frame poses and the bundle adjustment (see map_refine.h).
// Two passes: initial RMS 2.4 -> 0.9 px on 4 cm markers, and 4/6 instead of 3/6 seeds escape
// the mirrored minimum with 2 cm markers (three passes: no further gain; the rest is handled by
// the re-initialisations of kVariants).
constexpr int kResectionPasses = 2;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void Progress(const MapperOptions& o, const std::string& stage, double fraction) {
  if (o.progress) o.progress(stage, fraction);
}

std::string JoinIds(const std::vector<std::string>& ids) {
  std::string s;
  for (size_t i = 0; i < ids.size(); ++i) s += (i ? ", " : "") + ids[i];
  return s;
}

// Names why each unmapped camera is unmapped and what recording would connect it.
std::vector<std::string> ExplainUnmappedCameras(const DetectionSession& session,
                                                const HypothesisSet& hyps,
                                                const mapping::RigInit& rig, int reference,
                                                MapperSummary* summary) {
  std::vector<int> dets(session.cameras.size(), 0);
  for (const Detection& d : hyps.detections) ++dets[d.camera];
  std::vector<std::string> connected;
  for (size_t c = 0; c < session.cameras.size(); ++c)
    if (rig.mapped[c]) connected.push_back(session.cameras[c].id);
  std::vector<std::string> messages;
  for (size_t c = 0; c < session.cameras.size(); ++c) {
    if (rig.mapped[c]) continue;
    const std::string& id = session.cameras[c].id;
    std::string why;
    if (dets[c] == 0)
      why = "camera " + id + " has no usable marker detection: record frames where " + id +
            " sees the object";
    else
      why = "camera " + id + " never saw a marker in a frame where a camera connected to " +
            session.cameras[reference].id + " also saw the object: record frames where " + id +
            " and one of [" + JoinIds(connected) + "] see the object together";
    summary->cameras[c].why_not = why;
    messages.push_back(why);
  }
  return messages;
}

void FillReports(const DetectionSession& session, const HypothesisSet& hyps, const MapState& st,
                 MapperSummary* summary) {
  std::vector<double> cam_sq(session.cameras.size(), 0.0);
  std::map<int, double> marker_sq;
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!st.detection_active[k] || !st.frame_posed[d.frame] || !mapping::DetectionMapped(st, d))
      continue;
    const double e = mapping::DetectionSquaredError(st, d);
    if (e < 0) continue;
    ++summary->cameras[d.camera].observations;
    cam_sq[d.camera] += e;
    for (auto& m : summary->markers)
      if (m.id == d.marker) {
        ++m.observations;
        marker_sq[d.marker] += e;
      }
  }
  for (size_t c = 0; c < session.cameras.size(); ++c) {
    auto& r = summary->cameras[c];
    if (r.observations > 0) r.rms_px = std::sqrt(cam_sq[c] / (4.0 * r.observations));
  }
  for (auto& m : summary->markers)
    if (m.observations > 0) m.rms_px = std::sqrt(marker_sq[m.id] / (4.0 * m.observations));
}

struct Attempt {
  MapState st;
  mapping::BundleSummary ba;
  double cost = 0.0;
  double solve_seconds = 0.0;
  std::map<std::string, int> skipped;
};

// Huber cost of every mapped detection on its corner RMS (unposed or behind the camera: capped
// like a 10 * huber_px error), so that attempts which reject more detections are not favoured.
double RobustCost(const HypothesisSet& hyps, const MapState& st, double huber_px) {
  double cost = 0.0;
  for (const Detection& d : hyps.detections) {
    if (!mapping::DetectionMapped(st, d)) continue;
    const double e = st.frame_posed[d.frame] ? mapping::DetectionSquaredError(st, d) : -1.0;
    const double r = e < 0 ? 10.0 * huber_px : std::sqrt(e / 4.0);
    cost += r <= huber_px ? r * r : 2.0 * huber_px * r - huber_px * huber_px;
  }
  return cost;
}

// Frame poses -> resection passes -> bundle adjustment from one initial map and rig.
Attempt RunAttempt(const DetectionSession& session, const HypothesisSet& hyps,
                   const mapping::MarkerMapInit& markers, const mapping::RigInit& rig, int ref_cam,
                   const MapperOptions& options) {
  Attempt out;
  MapState& st = out.st;
  st.cameras = session.cameras;
  st.camera_mapped = rig.mapped;
  for (const Rigid3d& r : rig.rig_from_camera) st.camera_from_rig.push_back(r.Inverse());
  st.object_from_marker = markers.object_from_marker;
  st.detection_active.assign(hyps.detections.size(), true);
  Progress(options, "frame poses", 0.5);
  const int threads = mapping::ResolveThreads(options.geometry_threads);
  mapping::InitFramePoses(hyps, options.huber_px, &st, &out.skipped, threads);
  // Markers without a marker-pair edge to the reference (never in one image with a linked
  // marker) are placed through the cameras: the first resection picks, among the IPPE solutions
  // of all their detections in posed frames, the one that reprojects best (the identity start
  // loses to any sensible candidate). Those never seen in a posed frame stay unmapped.
  for (int id : mapping::UnconnectedMarkers(markers)) {
    bool seen = false;
    for (const Detection& d : hyps.detections)
      seen |= d.marker == id && st.frame_posed[d.frame] && st.camera_mapped[d.camera];
    if (seen) st.object_from_marker[id] = Rigid3d();
  }
  Progress(options, "map refinement", 0.55);
  for (int pass = 0; pass < kResectionPasses; ++pass)
    mapping::RefineMapByResection(hyps, ref_cam, markers.reference_marker, options, &st);
  Progress(options, "bundle adjustment", 0.6);
  const auto t1 = std::chrono::steady_clock::now();
  out.ba = mapping::RunBundle(hyps, ref_cam, markers.reference_marker, options, &st);
  if (options.recheck_frames) {
    mapping::FrameCheckOptions fo;
    fo.huber_px = options.huber_px;
    fo.geometry_threads = threads;
    const auto inactive = [&st] {
      return std::count(st.detection_active.begin(), st.detection_active.end(), false);
    };
    const auto inactive_before = inactive();
    std::vector<int64_t> t_ns;
    for (const FrameSet& fs : session.frames) t_ns.push_back(fs.t_ns);
    const auto check = mapping::RecheckFramePoses(hyps, fo, &t_ns, &st);
    if (check.frames_unresolved > 0)
      out.skipped["frame: pose ambiguous between IPPE solutions (no unambiguous neighbour)"] +=
          check.frames_unresolved;
    if (!check.frames_changed.empty()) {
      out.skipped[certificate::kReSolvedReason] += static_cast<int>(check.frames_changed.size());
      const mapping::BundleSummary again =
          mapping::RunBundle(hyps, ref_cam, markers.reference_marker, options, &st);
      out.ba.iterations += again.iterations;
      // Re-activated detections are no longer counted; the second pass counts its own.
      out.ba.outliers += again.outliers - static_cast<int>(inactive_before - inactive());
      out.ba.steep = again.steep;
      out.ba.final_rms_px = again.final_rms_px;
      out.ba.converged = again.converged;
      out.ba.report = again.report;
    }
  }
  out.solve_seconds = Seconds(t1);
  out.cost = RobustCost(hyps, st, options.huber_px);
  return out;
}

// Alternative initialisations {tree_root_rank, prefer_unambiguous, seed_salt, best_only}, tried
// in this order (deterministic). Measured on 2 cm markers (20 seeds each of 5 cameras at 0.2 and
// 0.3 px, 3 cameras at 0.2 px): attempt 0 alone recovers 1/8, 2/8, 3/8 of the seeds (the rest end
// at 3.2-15 px in a mirrored optimum); the first alternative (medoids from unambiguous
// detections) recovers most others, the second (map and rig from the better IPPE solution of
// every detection: a differently biased start, since the wrong optimum is a consistent
// mis-assignment of the ambiguous solutions) the remaining ones; 60/60 within two retries.
// Re-rooting the tree or re-seeding alone mostly fell back into the same optimum.
const std::vector<mapping::MarkerMapVariant> kVariants = {
    {0, true, 0, false},  {0, false, 1, true}, {1, false, 2, false}, {2, true, 3, true},
    {3, false, 4, false}, {1, true, 5, true},  {4, false, 6, false}, {5, true, 7, true},
    {6, false, 8, false}, {7, true, 9, true},  {2, false, 10, false}};

}  // namespace

bool MapperOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(tau_e >= 1.0)) return fail("tau_e must be >= 1");
  if (!(tau_n > 0.0)) return fail("tau_n must be > 0");
  if (min_marker_observations < 1) return fail("min_marker_observations must be >= 1");
  if (!(huber_px > 0.0)) return fail("huber_px must be > 0");
  if (!(max_view_angle_deg >= 0.0 && max_view_angle_deg < 90.0))
    return fail("max_view_angle_deg must be in [0, 90) (0: off)");
  if (std::isnan(max_frame_rotation_std_deg))
    return fail("max_frame_rotation_std_deg must be a number (<= 0: keep every frame)");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(function_tolerance > 0.0)) return fail("function_tolerance must be > 0");
  if (!(retry_above_rms_px > 0.0)) return fail("retry_above_rms_px must be > 0");
  if (!(retry_contradicted_fraction >= 0.0))
    return fail("retry_contradicted_fraction must be >= 0 (>= 1: not checked)");
  if (max_attempts < 1) return fail("max_attempts must be >= 1");
  if (medoid_samples < 1) return fail("medoid_samples must be >= 1");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  if (geometry_threads < 0) return fail("geometry_threads must be >= 0 (0: one per core)");
  if (object_id.empty()) return fail("object_id must not be empty");
  return true;
}

Result<MapperResult> RunMapper(const DetectionSession& session, const MapperOptions& options,
                               mapping::HypothesisSet* hypotheses,
                               mapping::BuiltHypotheses* built) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!options.Check(&why)) return MakeError("mapper options: " + why);
  if (session.cameras.empty()) return MakeError("the session has no cameras");
  for (const Camera& cam : session.cameras)
    if (!cam.Check(&why)) return MakeError("camera " + cam.id + ": " + why);
  int ref_cam = 0;
  if (!options.reference_camera.empty()) {
    ref_cam = -1;
    for (size_t c = 0; c < session.cameras.size(); ++c)
      if (session.cameras[c].id == options.reference_camera) ref_cam = static_cast<int>(c);
    if (ref_cam < 0)
      return MakeError("reference camera " + options.reference_camera + " is not in the session");
  }
  const std::string& ref_id = session.cameras[ref_cam].id;

  MapperResult result;
  MapperSummary& summary = result.summary;
  summary.frames_total = static_cast<int>(session.frames.size());
  Progress(options, "hypotheses", 0.0);
  Result<HypothesisSet> hyps_or = MakeError("no hypotheses");
  if (built && built->tau_e == options.tau_e) {
    hyps_or = std::move(built->set);
    for (const auto& [reason, n] : built->skipped) summary.skipped[reason] += n;
  } else {
    hyps_or = mapping::BuildHypotheses(session, options.tau_e, &summary.skipped,
                                       options.geometry_threads);
  }
  if (!hyps_or) return hyps_or.error();
  const std::map<int, int> rare =
      mapping::DropRareMarkers(options.min_marker_observations, &*hyps_or);
  const HypothesisSet& hyps = *hyps_or;
  if (hypotheses) *hypotheses = hyps;
  bool ref_seen = false;
  for (const Detection& d : hyps.detections) ref_seen |= d.camera == ref_cam;
  if (!ref_seen) return MakeError("reference camera " + ref_id + " has no usable marker detection");

  Progress(options, "marker map", 0.2);
  const int num_cams = static_cast<int>(session.cameras.size());
  auto init_or = mapping::InitMapAndRig(hyps, options, {}, num_cams, ref_cam);
  if (!init_or) return init_or.error();
  const mapping::MarkerMapInit& markers = init_or->markers;
  // Markers placed through the rig (init_or->placed_through_rig) are reported as any mapped
  // marker; the certificate names those seen with another marker in few images.
  for (const auto& [id, n] : hyps.marker_detections) {
    MarkerReport r;
    r.id = id;
    r.mapped = markers.object_from_marker.count(id) > 0;
    if (!r.mapped) {
      r.why_not = "marker " + std::to_string(id) +
                  " was never seen in one image together with a "
                  "marker linked to reference marker " +
                  std::to_string(markers.reference_marker) +
                  ": record frames where a camera sees both";
    }
    summary.markers.push_back(r);
  }
  for (const auto& [id, n] : rare) {
    MarkerReport r;
    r.id = id;
    r.observations = n;
    r.why_not = "marker " + std::to_string(id) + " has only " + std::to_string(n) +
                " usable detection(s), fewer than min_marker_observations = " +
                std::to_string(options.min_marker_observations) + " (likely a false detection)";
    summary.warnings.push_back(r.why_not + " (not mapped)");
    summary.markers.push_back(r);
  }
  std::sort(summary.markers.begin(), summary.markers.end(),
            [](const MarkerReport& a, const MarkerReport& b) { return a.id < b.id; });

  Progress(options, "rig", 0.4);
  const mapping::RigInit& rig = init_or->rig;
  summary.cameras.resize(num_cams);
  for (int c = 0; c < num_cams; ++c) {
    summary.cameras[c].id = session.cameras[c].id;
    summary.cameras[c].mapped = rig.mapped[c];
  }
  const auto unmapped = ExplainUnmappedCameras(session, hyps, rig, ref_cam, &summary);
  if (!unmapped.empty()) {
    if (!options.allow_unmapped_cameras) {
      std::string msg = "cannot calibrate every camera: ";
      for (size_t i = 0; i < unmapped.size(); ++i) msg += (i ? "; " : "") + unmapped[i];
      return MakeError(msg);
    }
    for (const auto& m : unmapped) summary.warnings.push_back(m + " (left out)");
  }

  // Attempt 0 is the paper's initialisation; the others only run when it ends far above the
  // noise level (a wrong IPPE optimum, see kVariants), and the lowest robust cost wins.
  Attempt best = RunAttempt(session, hyps, markers, rig, ref_cam, options);
  const int attempts = std::min(options.max_attempts, 1 + static_cast<int>(kVariants.size()));
  // A wrong optimum far above the noise shows in the RMS; a mirrored one of small far markers,
  // consistent over the rig at ~2x the noise, only in its detections: most of them fit their own
  // corners better in another IPPE basin than the solution's (basin_check.h).
  mapping::BasinCheckOptions bo;
  bo.threads = options.geometry_threads;
  std::vector<double> own_fits;
  mapping::BasinCheckSummary best_basins;  // of `best`, when checked
  bool basins_checked = false;
  const auto wrong = [&](const Attempt& at) {
    basins_checked = false;
    if (at.ba.final_rms_px > options.retry_above_rms_px) return true;
    if (!(options.retry_contradicted_fraction < 1.0)) return false;
    best_basins = mapping::CheckBasins(hyps, at.st, bo, &own_fits);
    basins_checked = true;
    return best_basins.Contradicted(options.retry_contradicted_fraction);
  };
  bool best_wrong = wrong(best);
  for (int a = 1; a < attempts && best_wrong; ++a) {
    const mapping::MarkerMapVariant& v = kVariants[(a - 1) % kVariants.size()];
    MapperOptions o = options;
    o.seed = options.seed + 1000003ull * v.seed_salt;
    HypothesisSet best_only;
    if (v.best_only) {
      best_only = hyps;
      for (Detection& d : best_only.detections) d.num_hypotheses = 1;
    }
    const HypothesisSet& init_hyps = v.best_only ? best_only : hyps;
    auto alt = mapping::InitMapAndRig(init_hyps, o, v, num_cams, ref_cam);
    if (!alt) continue;
    if (alt->rig.mapped != rig.mapped ||
        alt->markers.reference_marker != markers.reference_marker ||
        mapping::UnconnectedMarkers(alt->markers) != mapping::UnconnectedMarkers(markers))
      continue;  // same components by construction; guard the reports' consistency anyway
    Attempt next = RunAttempt(session, hyps, alt->markers, alt->rig, ref_cam, o);
    ++summary.skipped
          [best.ba.final_rms_px > options.retry_above_rms_px
               ? "attempt: re-initialised after a high final RMS"
               : "attempt: re-initialised: its detections contradict it (another IPPE basin)"];
    if (next.cost < best.cost) {
      best = std::move(next);
      best_wrong = wrong(best);
    }
  }
  if (best_wrong && best.ba.final_rms_px <= options.retry_above_rms_px)
    summary.warnings.push_back(
        "more detections fit their own corners decisively better in another IPPE solution than "
        "in the result after " +
        std::to_string(attempts) + " initialisations: probably a mirrored " +
        "optimum (small or distant markers); record views with larger markers or more cameras " +
        "at once");
  if (best.ba.final_rms_px > options.retry_above_rms_px)
    summary.warnings.push_back(
        "final RMS " + std::to_string(best.ba.final_rms_px) + " px is above retry_above_rms_px " +
        "after " + std::to_string(attempts) + " initialisations: probably a wrong optimum " +
        "(ambiguous marker poses); record views with larger markers or more cameras at once");
  MapState& st = best.st;
  for (auto& m : summary.markers) {
    if (m.mapped || rare.count(m.id)) continue;
    if (st.object_from_marker.count(m.id)) {
      m.mapped = true;  // placed through the cameras
      m.why_not.clear();
    } else {
      m.why_not += " (or be seen in a frame the cameras pose)";
      summary.warnings.push_back(m.why_not + " (dropped)");
    }
  }
  for (const auto& [reason, n] : best.skipped) summary.skipped[reason] += n;
  const mapping::BundleSummary& ba = best.ba;
  summary.init_seconds = Seconds(t0) - best.solve_seconds;
  summary.solve_seconds = best.solve_seconds;
  summary.initial_rms_px = ba.initial_rms_px;
  summary.final_rms_px = ba.final_rms_px;
  if (basins_checked) {  // the certificate reuses it instead of fitting every sample again
    summary.basin_detections = best_basins.detections;
    summary.basin_for = best_basins.for_solution;
    summary.basin_against = best_basins.against_solution;
  }
  summary.iterations = ba.iterations;
  if (ba.outliers > 0) summary.skipped["detection: outlier after bundle adjustment"] = ba.outliers;
  summary.size_free_detections = ba.steep;
  if (!ba.converged) summary.warnings.push_back("bundle adjustment: " + ba.report);

  // Frames whose every detection was rejected lose their pose.
  std::vector<int> active(st.frame_posed.size(), 0);
  for (size_t k = 0; k < hyps.detections.size(); ++k)
    if (st.detection_active[k] && mapping::DetectionMapped(st, hyps.detections[k]))
      ++active[hyps.detections[k].frame];
  for (size_t f = 0; f < st.frame_posed.size(); ++f)
    if (st.frame_posed[f] && active[f] == 0) {
      st.frame_posed[f] = false;
      ++summary.skipped["frame: every detection rejected as outlier"];
    }
  // Frames whose own corners leave the rotation undetermined (one camera, small near-frontal
  // coplanar markers: 1-sigma 3.8 deg, 10 deg off measured on the 3-camera paper rig at 1.3 m)
  // are dropped and counted rather than output.
  if (options.max_frame_rotation_std_deg > 0.0) {
    // final_rms_px is the RMS of the 2-D corner error; the covariance needs sigma per axis.
    const double sigma = std::max(ba.final_rms_px / std::sqrt(2.0), 0.05);
    std::vector<double> sd(st.frame_posed.size(), 0.0);
    mapping::ForEachIndex(static_cast<int>(sd.size()),
                          mapping::ResolveThreads(options.geometry_threads), [&](int f) {
                            if (!st.frame_posed[f]) return;
                            const auto obs = mapping::FrameObservations(st, hyps, f);
                            sd[f] = mapping::PoseRotationStdDeg(obs, st.rig_from_object[f], sigma);
                          });
    for (size_t f = 0; f < st.frame_posed.size(); ++f) {
      if (!st.frame_posed[f]) continue;
      if (sd[f] > options.max_frame_rotation_std_deg) {
        st.frame_posed[f] = false;
        ++summary.skipped["frame: rotation not determined by its own corners (dropped)"];
      }
    }
  }
  FillReports(session, hyps, st, &summary);

  Calibration& cal = result.calibration;
  cal.reference_camera = ref_id;
  for (int c = 0; c < num_cams; ++c)
    if (st.camera_mapped[c])
      cal.cameras.push_back({st.cameras[c],
                             c == ref_cam ? Rigid3d() : st.camera_from_rig[c].Inverse(),
                             session.ResponseGamma(c)});
  RigidObject object;
  object.id = options.object_id;
  object.reference_marker = markers.reference_marker;
  for (const auto& [id, pose] : st.object_from_marker)  // std::map: sorted by id
    object.markers.push_back(
        {id, session.MarkerSize(id), id == markers.reference_marker ? Rigid3d() : pose});
  cal.objects.push_back(object);

  for (size_t f = 0; f < st.frame_posed.size(); ++f) {
    if (!st.frame_posed[f]) continue;
    TrajectoryRow row;
    row.frame = session.frames[f].frame;
    row.t_ns = session.frames[f].t_ns;
    row.object = options.object_id;
    row.rig_from_object = st.rig_from_object[f];
    std::set<int> cams, mks;
    double sq = 0.0;
    int n = 0;
    for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k) {
      const Detection& d = hyps.detections[k];
      if (!st.detection_active[k] || !mapping::DetectionMapped(st, d)) continue;
      const double e = mapping::DetectionSquaredError(st, d);
      if (e < 0) continue;
      sq += e;
      n += 4;
      cams.insert(d.camera);
      mks.insert(d.marker);
    }
    row.rms_px = n > 0 ? std::sqrt(sq / n) : 0.0;
    row.cameras = static_cast<int>(cams.size());
    row.markers = static_cast<int>(mks.size());
    result.trajectory.push_back(row);
  }
  summary.frames_posed = static_cast<int>(result.trajectory.size());
  Progress(options, "done", 1.0);
  return result;
}

}  // namespace mct
