// RunMultiObjectMapper / AddObjectToCalibration (multi_object.h): per-object RunMapper, rigs
// joined through a shared camera, then one joint bundle adjustment over (frame, object) poses.
#include "core/mapping/multi_object.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <optional>
#include <set>

#include "core/mapping/bundle.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/state.h"

namespace mct {
namespace {

using mapping::Detection;

std::string IdList(const std::vector<int>& ids) {
  std::string s;
  for (size_t i = 0; i < ids.size(); ++i) s += (i ? "," : "") + std::to_string(ids[i]);
  return s;
}

std::vector<int> DetectionsPerCamera(const DetectionSession& session) {
  std::vector<int> n(session.cameras.size(), 0);
  for (const FrameSet& fs : session.frames)
    for (size_t c = 0; c < fs.cameras.size() && c < n.size(); ++c)
      n[c] += static_cast<int>(fs.cameras[c].size());
  return n;
}

// Listed markers that do not move rigidly together: an error naming the object and the pair.
Status CheckObjectsRigid(const std::vector<PairRigidity>& pairs,
                         const std::vector<ObjectMarkers>& objs) {
  std::map<int, std::string> owner;
  for (const auto& o : objs)
    for (int id : o.markers) owner[id] = o.id;
  for (const auto& p : pairs) {
    if (p.rigid || !owner.count(p.a) || !owner.count(p.b) || owner[p.a] != owner[p.b]) continue;
    char buf[256];
    std::snprintf(
        buf, sizeof buf,
        "their distance varies by %.1f mm (median absolute deviation over %d images, "
        "tolerance %.1f mm), their relative rotation by %.1f deg (%.1f times its expected "
        "noise)",
        1e3 * p.distance_mad_m, p.images, 1e3 * p.tolerance_m, p.rotation_mad_deg,
        p.rotation_noise_ratio);
    return MakeError("markers " + std::to_string(p.a) + " and " + std::to_string(p.b) +
                     " of object " + owner[p.a] + " do not move rigidly together (" + buf +
                     "): they are on different objects, or one is loose");
  }
  return OkStatus();
}

Status CheckObjectsRigid(const DetectionSession& session, const std::vector<ObjectMarkers>& objs,
                         const RigidityOptions& options, double tau_e) {
  auto pairs = MeasurePairRigidity(session, options, tau_e);
  if (!pairs.ok()) return pairs.error();
  return CheckObjectsRigid(*pairs, objs);
}

// One object mapped alone, its rig expressed in the common rig frame.
struct ObjectRun {
  ObjectMarkers spec;
  MapperResult result;
  Rigid3d common_from_run;
};

// Maps `spec` alone with reference camera `ref` (an index of session.cameras).
Result<ObjectRun> MapOneObject(const DetectionSession& session, const ObjectMarkers& spec, int ref,
                               const MapperOptions& base) {
  MapperOptions o = base;
  o.object_id = spec.id;
  o.reference_marker = -1;
  o.reference_camera = session.cameras[ref].id;
  o.allow_unmapped_cameras = true;  // another object may map it; checked on the union
  o.progress = nullptr;
  const std::set<int> ids(spec.markers.begin(), spec.markers.end());
  auto r = RunMapper(SessionWithMarkers(session, ids), o);
  if (!r.ok()) return MakeError("object " + spec.id + ": " + r.error().message);
  const RigidObject& obj = r->calibration.objects.at(0);
  if (obj.markers.size() < 2)
    return MakeError("object " + spec.id + " has " + std::to_string(obj.markers.size()) +
                     " mapped marker(s) of [" + IdList(spec.markers) +
                     "]: at least 2 are needed; record frames where its markers are seen together");
  ObjectRun run;
  run.spec = spec;
  run.result = std::move(*r);
  return run;
}

// The joint adjustment: state from the runs (cameras given), one virtual frame per (frame set,
// object) with only that object's detections.
struct Joint {
  std::vector<Camera> cameras;
  std::vector<bool> camera_mapped;
  std::vector<Rigid3d> rig_from_camera;
  mapping::BundleGauge gauge;
};

Result<MultiObjectResult> JointAdjust(const DetectionSession& session,
                                      const std::vector<ObjectRun>& runs, const Joint& joint,
                                      const MapperOptions& options) {
  const int K = static_cast<int>(runs.size());
  const int F = static_cast<int>(session.frames.size());
  DetectionSession virt = session;
  virt.cameras = joint.cameras;
  virt.frames.clear();
  std::map<int, int> owner;  // marker -> run
  for (int k = 0; k < K; ++k)
    for (const auto& m : runs[k].result.calibration.objects[0].markers) owner[m.id] = k;
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < K; ++k) {
      FrameSet fs = session.frames[f];
      for (auto& cam : fs.cameras)
        cam.erase(std::remove_if(cam.begin(), cam.end(),
                                 [&](const MarkerObservation& o) {
                                   auto it = owner.find(o.id);
                                   return it == owner.end() || it->second != k;
                                 }),
                  cam.end());
      virt.frames.push_back(std::move(fs));
    }
  std::map<std::string, int> skipped;
  auto hyps_or = mapping::BuildHypotheses(virt, options.tau_e, &skipped, options.geometry_threads);
  if (!hyps_or.ok()) return hyps_or.error();  // the runs built the same detections already
  const mapping::HypothesisSet& hyps = *hyps_or;

  mapping::MapState st;
  st.cameras = joint.cameras;
  st.camera_mapped = joint.camera_mapped;
  for (const Rigid3d& r : joint.rig_from_camera) st.camera_from_rig.push_back(r.Inverse());
  st.frame_posed.assign(static_cast<size_t>(F) * K, false);
  st.rig_from_object.assign(static_cast<size_t>(F) * K, Rigid3d());
  std::map<int64_t, int> frame_index;
  for (int f = 0; f < F; ++f) frame_index[session.frames[f].frame] = f;
  for (int k = 0; k < K; ++k) {
    for (const auto& m : runs[k].result.calibration.objects[0].markers)
      st.object_from_marker[m.id] = m.object_from_marker;
    for (const TrajectoryRow& row : runs[k].result.trajectory) {
      const int v = frame_index.at(row.frame) * K + k;
      st.frame_posed[v] = true;
      st.rig_from_object[v] = runs[k].common_from_run * row.rig_from_object;
    }
  }
  st.detection_active.assign(hyps.detections.size(), true);
  const auto t0 = std::chrono::steady_clock::now();
  const mapping::BundleSummary ba = mapping::RunBundle(hyps, joint.gauge, options, &st);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  MultiObjectResult out;
  MapperResult& res = out.result;
  MapperSummary& sum = res.summary;
  sum.frames_total = F;
  sum.initial_rms_px = ba.initial_rms_px;
  sum.final_rms_px = ba.final_rms_px;
  sum.iterations = ba.iterations;
  sum.solve_seconds = seconds;
  if (ba.outliers > 0) sum.skipped["detection: outlier after the joint adjustment"] = ba.outliers;
  sum.size_free_detections = ba.steep;
  if (!ba.converged) sum.warnings.push_back("joint bundle adjustment: " + ba.report);
  for (size_t c = 0; c < st.cameras.size(); ++c) {
    CameraReport r;
    r.id = st.cameras[c].id;
    r.mapped = st.camera_mapped[c];
    if (!r.mapped) r.why_not = "no object connects it to the other cameras";
    sum.cameras.push_back(r);
  }
  std::vector<double> cam_sq(st.cameras.size(), 0.0);
  std::map<int, std::pair<int, double>> marker_sq;
  std::vector<std::pair<int, double>> frame_sq(st.frame_posed.size(), {0, 0.0});
  std::vector<std::set<int>> frame_cams(st.frame_posed.size()),
      frame_markers(st.frame_posed.size());
  for (size_t i = 0; i < hyps.detections.size(); ++i) {
    const Detection& d = hyps.detections[i];
    if (!st.detection_active[i] || !st.frame_posed[d.frame] || !mapping::DetectionMapped(st, d))
      continue;
    const double e = mapping::DetectionSquaredError(st, d);
    if (e < 0) continue;
    ++sum.cameras[d.camera].observations;
    cam_sq[d.camera] += e;
    ++marker_sq[d.marker].first;
    marker_sq[d.marker].second += e;
    ++frame_sq[d.frame].first;
    frame_sq[d.frame].second += e;
    frame_cams[d.frame].insert(d.camera);
    frame_markers[d.frame].insert(d.marker);
  }
  for (size_t c = 0; c < st.cameras.size(); ++c)
    if (sum.cameras[c].observations > 0)
      sum.cameras[c].rms_px = std::sqrt(cam_sq[c] / (4.0 * sum.cameras[c].observations));
  std::set<int> frames_posed;
  for (int k = 0; k < K; ++k) {
    const RigidObject& mapped = runs[k].result.calibration.objects[0];
    RigidObject obj = mapped;
    for (auto& m : obj.markers)
      m.object_from_marker =
          m.id == obj.reference_marker ? Rigid3d() : st.object_from_marker.at(m.id);
    res.calibration.objects.push_back(obj);
    for (MarkerReport m : runs[k].result.summary.markers) {
      if (auto it = marker_sq.find(m.id); it != marker_sq.end()) {
        m.observations = it->second.first;
        m.rms_px = std::sqrt(it->second.second / (4.0 * m.observations));
      }
      sum.markers.push_back(m);
    }
    for (const auto& w : runs[k].result.summary.warnings)
      sum.warnings.push_back("object " + runs[k].spec.id + ": " + w);
    for (const auto& [reason, n] : runs[k].result.summary.skipped)
      sum.skipped["object " + runs[k].spec.id + ": " + reason] += n;
    out.objects.push_back(runs[k].result.summary);
    out.groups.push_back(runs[k].spec);
  }
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < K; ++k) {
      const int v = f * K + k;
      if (!st.frame_posed[v] || frame_sq[v].first == 0) continue;  // every detection rejected
      TrajectoryRow row;
      row.frame = session.frames[f].frame;
      row.t_ns = session.frames[f].t_ns;
      row.object = runs[k].spec.id;
      row.rig_from_object = st.rig_from_object[v];
      row.rms_px = std::sqrt(frame_sq[v].second / (4.0 * frame_sq[v].first));
      row.cameras = static_cast<int>(frame_cams[v].size());
      row.markers = static_cast<int>(frame_markers[v].size());
      res.trajectory.push_back(row);
      frames_posed.insert(f);
    }
  sum.frames_posed = static_cast<int>(frames_posed.size());
  for (size_t c = 0; c < st.cameras.size(); ++c)
    if (st.camera_mapped[c])
      res.calibration.cameras.push_back(
          {st.cameras[c], st.camera_from_rig[c].Inverse(), session.ResponseGamma(c)});
  return out;
}

Status CheckSpecs(const std::vector<ObjectMarkers>& objects) {
  std::map<int, std::string> owner;
  std::set<std::string> ids;
  for (const auto& o : objects) {
    if (o.id.empty()) return MakeError("an object has an empty id");
    if (!ids.insert(o.id).second) return MakeError("object " + o.id + " is listed twice");
    if (o.markers.size() < 2) return MakeError("object " + o.id + " has fewer than 2 markers");
    for (int id : o.markers) {
      auto [it, fresh] = owner.emplace(id, o.id);
      if (!fresh)
        return MakeError("marker " + std::to_string(id) + " is on both " + it->second + " and " +
                         o.id);
    }
  }
  return OkStatus();
}

Status CheckSeen(const DetectionSession& session, const ObjectMarkers& o) {
  const auto n =
      DetectionsPerCamera(SessionWithMarkers(session, {o.markers.begin(), o.markers.end()}));
  if (std::accumulate(n.begin(), n.end(), 0) == 0)
    return MakeError("object " + o.id + " (markers " + IdList(o.markers) +
                     ") is never seen in the session: none of its markers is detected");
  return OkStatus();
}

}  // namespace

bool MultiObjectOptions::Check(std::string* why) const {
  if (!mapper.Check(why) || !rigidity.Check(why)) return false;
  Status s = CheckSpecs(objects);
  if (!s.ok() && why) *why = s.error().message;
  return s.ok();
}

Result<MultiObjectResult> RunMultiObjectMapper(const DetectionSession& session,
                                               const MultiObjectOptions& options,
                                               const std::vector<PairRigidity>* pairs) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!options.Check(&why)) return MakeError("multi-object options: " + why);
  if (session.cameras.empty()) return MakeError("the session has no cameras");
  std::vector<PairRigidity> measured;
  if (!pairs) {
    auto m = MeasurePairRigidity(session, options.rigidity, options.mapper.tau_e);
    if (!m.ok()) return m.error();
    measured = std::move(*m);
    pairs = &measured;
  }
  std::vector<std::string> warnings;
  std::vector<ObjectMarkers> objects = options.objects;
  if (objects.empty()) {
    auto g = GroupRigidMarkers(session, *pairs, &warnings);
    if (!g.ok()) return g.error();
    objects = *g;
  } else if (Status s = CheckObjectsRigid(*pairs, objects); !s.ok()) {
    return s.error();
  }
  for (const auto& o : objects)
    if (Status s = CheckSeen(session, o); !s.ok()) return s.error();
  int ref = 0;
  for (size_t c = 0; c < session.cameras.size(); ++c)
    if (session.cameras[c].id == options.mapper.reference_camera) ref = static_cast<int>(c);
  if (!options.mapper.reference_camera.empty() &&
      session.cameras[ref].id != options.mapper.reference_camera)
    return MakeError("reference camera " + options.mapper.reference_camera +
                     " is not in the session");

  // Objects the reference camera sees first; the others through a camera already placed (the
  // one that sees them most), until none is left or none can be placed.
  const int C = static_cast<int>(session.cameras.size());
  std::vector<bool> placed(C, false);
  std::vector<Rigid3d> rig_from_camera(C);
  std::vector<int> best_obs(C, 0);
  placed[ref] = true;
  std::vector<std::optional<ObjectRun>> runs(objects.size());
  for (bool progress = true; progress;) {
    progress = false;
    for (size_t k = 0; k < objects.size(); ++k) {
      if (runs[k]) continue;
      const auto n = DetectionsPerCamera(
          SessionWithMarkers(session, {objects[k].markers.begin(), objects[k].markers.end()}));
      int via = n[ref] > 0 ? ref : -1;
      for (int c = 0; c < C && via != ref; ++c)
        if (placed[c] && n[c] > 0 && (via < 0 || n[c] > n[via])) via = c;
      if (via < 0) continue;
      auto run = MapOneObject(session, objects[k], via, options.mapper);
      if (!run.ok()) return run.error();
      run->common_from_run = rig_from_camera[via];
      for (size_t i = 0; i < run->result.summary.cameras.size(); ++i) {
        const CameraReport& cr = run->result.summary.cameras[i];
        if (!cr.mapped || i == static_cast<size_t>(ref) || cr.observations <= best_obs[i]) continue;
        const int ci = run->result.calibration.CameraIndex(cr.id);
        rig_from_camera[i] =
            run->common_from_run * run->result.calibration.cameras[ci].rig_from_camera;
        best_obs[i] = cr.observations;
        placed[i] = true;
      }
      runs[k] = std::move(*run);
      progress = true;
    }
  }
  Joint joint;
  joint.cameras = session.cameras;
  joint.rig_from_camera = rig_from_camera;
  joint.gauge.reference_camera = ref;
  std::vector<ObjectRun> done;
  for (size_t k = 0; k < objects.size(); ++k) {
    if (!runs[k])
      return MakeError("object " + objects[k].id +
                       " is seen only by cameras that no other object connects to the reference "
                       "camera " +
                       session.cameras[ref].id +
                       ": record frames where it is seen by a camera that sees another object");
    joint.gauge.fixed_markers.insert(runs[k]->result.calibration.objects[0].reference_marker);
    done.push_back(std::move(*runs[k]));
  }
  std::vector<std::string> unmapped;
  for (int c = 0; c < C; ++c)
    if (!placed[c]) unmapped.push_back(session.cameras[c].id);
  if (!unmapped.empty() && !options.mapper.allow_unmapped_cameras) {
    std::string list;
    for (const auto& id : unmapped) list += (list.empty() ? "" : ", ") + id;
    return MakeError("cannot calibrate every camera: no object connects [" + list +
                     "] to the reference camera " + session.cameras[ref].id +
                     "; record frames where they see an object together with a mapped camera");
  }
  joint.camera_mapped = placed;
  auto joined = JointAdjust(session, done, joint, options.mapper);
  if (!joined.ok()) return joined.error();
  MultiObjectResult& out = *joined;
  out.result.calibration.reference_camera = session.cameras[ref].id;
  for (const auto& w : warnings) out.result.summary.warnings.push_back(w);
  out.result.summary.init_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() -
      out.result.summary.solve_seconds;
  return joined;
}

Result<MultiObjectResult> AddObjectToCalibration(const DetectionSession& session,
                                                 const Calibration& installed,
                                                 const AddObjectOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!options.mapper.Check(&why)) return MakeError("mapper options: " + why);
  if (!options.rigidity.Check(&why)) return MakeError("rigidity options: " + why);
  if (options.id.empty()) return MakeError("the new object needs an id");
  std::map<int, std::string> owner;
  for (const auto& obj : installed.objects) {
    if (obj.id == options.id)
      return MakeError("object " + options.id + " is already in the installed calibration");
    for (const auto& m : obj.markers) owner[m.id] = obj.id;
  }
  ObjectMarkers spec{options.id, options.markers};
  std::sort(spec.markers.begin(), spec.markers.end());
  spec.markers.erase(std::unique(spec.markers.begin(), spec.markers.end()), spec.markers.end());
  for (int id : spec.markers)
    if (owner.count(id))
      return MakeError("marker " + std::to_string(id) + " is on both " + owner[id] +
                       " (installed) and " + options.id + ": a marker id identifies one object");
  // The session's cameras with the installed intrinsics (held fixed); others left out.
  DetectionSession s = session;
  std::vector<int> installed_index;
  for (size_t c = 0; c < session.cameras.size(); ++c) {
    const int i = installed.CameraIndex(session.cameras[c].id);
    if (i < 0)
      return MakeError("camera " + session.cameras[c].id +
                       " is not in the installed calibration: recalibrate the rig with it first");
    s.cameras[c] = installed.cameras[i].camera;
    installed_index.push_back(i);
  }
  if (spec.markers.empty()) {
    std::set<int> seen;
    for (const FrameSet& fs : s.frames)
      for (const auto& cam : fs.cameras)
        for (const auto& o : cam)
          if (!owner.count(o.id)) seen.insert(o.id);
    spec.markers.assign(seen.begin(), seen.end());
    if (spec.markers.empty())
      return MakeError("no marker in the session is off the installed objects: give --markers");
  }
  if (spec.markers.size() < 2)
    return MakeError("object " + spec.id + " has fewer than 2 markers (" + IdList(spec.markers) +
                     ")");
  if (Status st = CheckSeen(s, spec); !st.ok()) return st.error();
  if (Status st = CheckObjectsRigid(s, {spec}, options.rigidity, options.mapper.tau_e); !st.ok())
    return st.error();
  // Mapped alone from the camera that sees it most (the installed reference when it sees it).
  const auto n =
      DetectionsPerCamera(SessionWithMarkers(s, {spec.markers.begin(), spec.markers.end()}));
  int via = 0;
  for (size_t c = 0; c < n.size(); ++c) {
    if (s.cameras[c].id == installed.reference_camera && n[c] > 0) {
      via = static_cast<int>(c);
      break;
    }
    if (n[c] > n[via]) via = static_cast<int>(c);
  }
  auto run = MapOneObject(s, spec, via, options.mapper);
  if (!run.ok()) return run.error();
  run->common_from_run = installed.cameras[installed_index[via]].rig_from_camera;
  Joint joint;
  joint.cameras = s.cameras;
  joint.camera_mapped.assign(s.cameras.size(), true);
  for (int i : installed_index)
    joint.rig_from_camera.push_back(installed.cameras[i].rig_from_camera);
  joint.gauge.all_cameras_fixed = true;
  joint.gauge.fixed_markers.insert(run->result.calibration.objects[0].reference_marker);
  std::vector<ObjectRun> runs;
  runs.push_back(std::move(*run));
  auto joined = JointAdjust(s, runs, joint, options.mapper);
  if (!joined.ok()) return joined.error();
  MultiObjectResult& out = *joined;
  Calibration merged = installed;
  merged.objects.push_back(out.result.calibration.objects.at(0));
  out.result.calibration = merged;
  out.result.summary.init_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() -
      out.result.summary.solve_seconds;
  return joined;
}

}  // namespace mct
