// ComputeCertificate's measurements: the noise estimate and the held-out check (the verdict's
// rules are in certificate_verdict.cc).
#include "core/mapping/certificate.h"
#include "core/base/median.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <future>
#include <limits>
#include <system_error>

#include "core/mapping/basin_check.h"
#include "core/mapping/bundle.h"
#include "core/mapping/certificate_internal.h"
#include "core/mapping/frame_check.h"
#include "core/mapping/frame_poses.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/parallel.h"
#include "core/mapping/state.h"

namespace mct {
namespace {

using mapping::Detection;
using mapping::HypothesisSet;
using mapping::MapState;

// The result as a MapState over the session's hypotheses (every detection active).
bool StateFromResult(const DetectionSession& session, const MapperResult& result,
                     const HypothesisSet& hyps, MapState* st, int* ref_cam, int* ref_marker,
                     std::string* why) {
  const Calibration& cal = result.calibration;
  if (cal.objects.size() != 1) return (*why = "the result must hold one object"), false;
  const size_t n = session.cameras.size();
  st->cameras = session.cameras;
  st->camera_mapped.assign(n, false);
  st->camera_from_rig.assign(n, Rigid3d());
  *ref_cam = -1;
  for (size_t c = 0; c < n; ++c) {
    const int k = cal.CameraIndex(session.cameras[c].id);
    if (k < 0) continue;
    st->cameras[c] = cal.cameras[k].camera;
    st->camera_mapped[c] = true;
    st->camera_from_rig[c] = cal.cameras[k].rig_from_camera.Inverse();
    if (cal.cameras[k].camera.id == cal.reference_camera) *ref_cam = static_cast<int>(c);
  }
  if (*ref_cam < 0) return (*why = "the reference camera is not in the session"), false;
  for (const MarkerPlacement& m : cal.objects[0].markers)
    st->object_from_marker[m.id] = m.object_from_marker;
  *ref_marker = cal.objects[0].reference_marker;
  std::map<int64_t, const TrajectoryRow*> rows;
  for (const TrajectoryRow& r : result.trajectory) rows[r.frame] = &r;
  st->frame_posed.assign(session.frames.size(), false);
  st->rig_from_object.assign(session.frames.size(), Rigid3d());
  for (size_t f = 0; f < session.frames.size(); ++f) {
    auto it = rows.find(session.frames[f].frame);
    if (it == rows.end()) continue;
    st->frame_posed[f] = true;
    st->rig_from_object[f] = it->second->rig_from_object;
  }
  st->detection_active.assign(hyps.detections.size(), true);
  return true;
}

// Each detection's own fit: its 4 corners against the best 6-dof marker pose (least squares).
// For Gaussian corner noise of sigma per axis the squared residual is sigma^2 chi^2(2), whose
// median is 2 ln 2 sigma^2; the 2-D RMS per corner is sqrt(2) sigma. The median ignores false
// detections and blunders. The fit starts from the result's pose of the marker (the basin the
// other cameras and markers chose), else IPPE's best solution: choosing, per detection, the
// solution that fits it best would favour the noise draws that fit either (measured 8 % low on
// the 5-camera synthetic rig; keeping only unambiguous detections, up to 8x low). The camera
// model undistorts, so an intrinsics error leaks in a little, far less than into the BA.
double NoisePx(const std::vector<double>& ss) {
  return std::sqrt(2.0 * Median(ss) / (2.0 * std::log(2.0)));
}

// The fits on `threads` (each detection alone), collected in detection order.
void EstimateNoise(const HypothesisSet& hyps, const MapState& st, int threads, Certificate* out) {
  std::vector<double> fit(hyps.detections.size());
  mapping::ForEachIndex(static_cast<int>(fit.size()), threads, [&](int k) {
    const Detection& d = hyps.detections[k];
    Rigid3d start = d.camera_from_marker[0];
    if (st.frame_posed[d.frame] && mapping::DetectionMapped(st, d))
      start = st.camera_from_rig[d.camera] * st.rig_from_object[d.frame] *
              st.object_from_marker.at(d.marker);
    fit[k] = mapping::FitMarkerAlone(st.cameras[d.camera], d, start);
  });
  std::vector<double> ss;
  std::vector<std::vector<double>> per_camera(st.cameras.size());
  for (size_t k = 0; k < fit.size(); ++k) {
    const Detection& d = hyps.detections[k];
    const double e = fit[k];
    if (!std::isfinite(e)) continue;
    ss.push_back(e);
    per_camera[d.camera].push_back(e);
  }
  out->noise_detections = static_cast<int>(ss.size());
  out->noise_px = NoisePx(ss);
  for (size_t c = 0; c < per_camera.size(); ++c) out->cameras[c].noise_px = NoisePx(per_camera[c]);
}

// Frame f's images (one camera each) with a mapped marker, each posed alone with the map fixed:
// the squared errors of their counted corners, in detection order, with their camera.
std::vector<std::pair<int, double>> FrameImagesAlone(const HypothesisSet& hyps, const MapState& st,
                                                     int f, double huber_px) {
  std::vector<std::pair<int, double>> out;
  for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1];) {
    const int cam = hyps.detections[k].camera;
    std::vector<mapping::PoseObservation> obs;
    Rigid3d start;
    bool have_start = false;
    for (; k < hyps.frame_begin[f + 1] && hyps.detections[k].camera == cam; ++k) {
      const Detection& d = hyps.detections[k];
      if (!mapping::DetectionMapped(st, d)) continue;
      mapping::PoseObservation o;
      o.camera = &st.cameras[cam];
      o.R_ct = Eigen::Matrix3d::Identity();
      const Rigid3d& object_from_marker = st.object_from_marker.at(d.marker);
      const auto corners = MarkerCorners(d.side);
      for (int l = 0; l < 4; ++l) o.points[l] = object_from_marker * corners[l];
      o.observed = &d.corners;
      obs.push_back(o);
      if (!have_start && st.frame_posed[f]) {
        start = st.camera_from_rig[cam] * st.rig_from_object[f];
        have_start = true;
      } else if (!have_start) {
        start = d.camera_from_marker[0] * object_from_marker.Inverse();
        have_start = true;
      }
    }
    if (obs.empty()) continue;
    const Rigid3d pose = mapping::RefinePose(obs, start, huber_px, 10);
    for (const auto& o : obs)
      for (int l = 0; l < 4; ++l) {
        Eigen::Vector2d uv;
        if (!Project(*o.camera, pose * o.points[l], &uv)) continue;
        const double e2 = (uv - (*o.observed)[l]).squaredNorm();
        // The BA's outlier rule in spirit: a corner 3 Huber scales off is not counted.
        if (e2 > 9.0 * huber_px * huber_px) continue;
        out.push_back({cam, e2});
      }
  }
  return out;
}

// Every frame's images posed alone (on `threads`), summed in frame order.
void FitImagesAlone(const HypothesisSet& hyps, const MapState& st, double huber_px, int threads,
                    Certificate* out) {
  const int num_frames = static_cast<int>(hyps.frame_begin.size()) - 1;
  std::vector<std::vector<std::pair<int, double>>> errors(std::max(0, num_frames));
  mapping::ForEachIndex(num_frames, threads,
                        [&](int f) { errors[f] = FrameImagesAlone(hyps, st, f, huber_px); });
  double sq = 0.0;
  long n = 0;
  std::vector<double> cam_sq(st.cameras.size(), 0.0);
  std::vector<long> cam_n(st.cameras.size(), 0);
  for (const auto& frame : errors)
    for (const auto& [cam, e2] : frame) {
      sq += e2, ++n;
      cam_sq[cam] += e2, ++cam_n[cam];
    }
  out->image_rms_px = n > 0 ? std::sqrt(sq / n) : 0.0;
  for (size_t c = 0; c < st.cameras.size(); ++c)
    out->cameras[c].image_rms_px = cam_n[c] > 0 ? std::sqrt(cam_sq[c] / cam_n[c]) : 0.0;
}

// Per mapped marker: the images (frame, camera) in which another mapped marker is seen too.
void CountCoVisible(const HypothesisSet& hyps, const MapState& st, Certificate* out) {
  std::map<int, int> count;
  for (size_t f = 0; f + 1 < hyps.frame_begin.size(); ++f) {
    // Detections are sorted by (frame, camera, marker): one image is one run of a camera.
    for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1];) {
      int end = k, mapped = 0;
      while (end < hyps.frame_begin[f + 1] &&
             hyps.detections[end].camera == hyps.detections[k].camera)
        mapped += mapping::DetectionMapped(st, hyps.detections[end++]);
      for (int i = k; i < end && mapped >= 2; ++i)
        if (mapping::DetectionMapped(st, hyps.detections[i])) ++count[hyps.detections[i].marker];
      k = end;
    }
  }
  for (CertificateEntry& m : out->markers) m.co_visible_images = count[std::stoi(m.id)];
}

// Contiguous blocks of >= block_s, spread evenly over the recording: frames in them -> true.
std::vector<bool> HeldOutFrames(const DetectionSession& s, const CertificateOptions& o,
                                Certificate* out) {
  std::vector<bool> held(s.frames.size(), false);
  if (s.frames.size() < 2) {
    out->held_out_note = "fewer than 2 frame sets";
    return held;
  }
  const double t0 = s.frames.front().t_ns * 1e-9, t1 = s.frames.back().t_ns * 1e-9;
  const double span = t1 - t0;
  // At least one block, but the fit keeps >= 2/3 of the recording.
  if (span < 3.0 * o.held_out_block_s) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "the recording (%.1f s) is shorter than 3 held-out blocks of %.1f s", span,
                  o.held_out_block_s);
    out->held_out_note = buf;
    return held;
  }
  const int blocks =
      std::max(1, static_cast<int>(std::lround(o.held_out_fraction * span / o.held_out_block_s)));
  for (int b = 0; b < blocks; ++b) {
    const double mid = t0 + span * (b + 0.5) / blocks;
    for (size_t f = 0; f < s.frames.size(); ++f) {
      const double t = s.frames[f].t_ns * 1e-9;
      if (std::abs(t - mid) <= 0.5 * o.held_out_block_s) held[f] = true;
    }
  }
  out->held_out_blocks = blocks;
  return held;
}

struct Accum {
  double sq = 0.0;
  double sq_m = 0.0;  // the same at the markers (m^2)
  int n = 0;
  double Rms() const { return n > 0 ? std::sqrt(sq / (4.0 * n)) : 0.0; }
  double RmsM() const { return n > 0 ? std::sqrt(sq_m / (4.0 * n)) : 0.0; }
  void Add(double e, double m_per_px) { sq += e, sq_m += e * m_per_px * m_per_px, ++n; }
};

// Metres at the marker per pixel of image error: its centre's depth over the focal length.
double MetresPerPixel(const MapState& st, const Detection& d) {
  const Eigen::Vector3d centre = (st.camera_from_rig[d.camera] * st.rig_from_object[d.frame] *
                                  st.object_from_marker.at(d.marker))
                                     .translation;
  const Camera& cam = st.cameras[d.camera];
  return std::abs(centre.z()) / (0.5 * (cam.params[0] + cam.params[1]));
}

// The held-out check: a re-fit of map and rig without the held-out frames (BA from the result,
// with its outlier pass), the held-out frames posed with it fixed. Detections above the re-fit's
// outlier threshold are left out of the held-out RMS as the BA leaves them out of its own.
void HeldOutCheck(const DetectionSession& session, const HypothesisSet& hyps, MapState st,
                  int ref_cam, int ref_marker, const MapperOptions& mapper,
                  const CertificateOptions& o, Certificate* out) {
  const std::vector<bool> held = HeldOutFrames(session, o, out);
  if (out->held_out_blocks == 0) return;
  std::vector<bool> held_det(hyps.detections.size(), false);
  for (size_t k = 0; k < hyps.detections.size(); ++k) held_det[k] = held[hyps.detections[k].frame];
  for (size_t f = 0; f < held.size(); ++f) {
    out->held_out_frames += held[f];
    if (held[f]) st.frame_posed[f] = false;
  }
  MapperOptions mo = mapper;
  mo.progress = nullptr;
  mapping::RunBundle(hyps, ref_cam, ref_marker, mo, &st);

  std::vector<Accum> cam_fit(session.cameras.size()), cam_ho(session.cameras.size());
  std::map<int, Accum> mk_fit, mk_ho;
  std::vector<double> fit_rms;
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (held_det[k] || !st.detection_active[k] || !st.frame_posed[d.frame] ||
        !mapping::DetectionMapped(st, d))
      continue;
    const double e = mapping::DetectionSquaredError(st, d);
    if (e < 0) continue;
    const double m = MetresPerPixel(st, d);
    cam_fit[d.camera].Add(e, m);
    mk_fit[d.marker].Add(e, m);
    fit_rms.push_back(std::sqrt(e / 4.0));
  }
  // The held-out frames: every mapped detection active again, posed as InitFramePoses does.
  MapState ho = st;
  for (size_t k = 0; k < hyps.detections.size(); ++k)
    if (held_det[k]) ho.detection_active[k] = true;
  std::map<std::string, int> skipped;
  const int threads = mapping::ResolveThreads(mapper.geometry_threads);
  mapping::InitFramePoses(hyps, mapper.huber_px, &ho, &skipped, threads);
  // ... and re-scored against their IPPE alternatives as the solve does after its BA: without
  // it one mirrored held-out frame of 60 raised two cameras' ratios to 1.45 (rig3, 4 s, seed 5).
  if (mapper.recheck_frames) {
    mapping::FrameCheckOptions fo;
    fo.huber_px = mapper.huber_px;
    fo.geometry_threads = threads;
    std::vector<int64_t> t_ns;
    for (const FrameSet& fs : session.frames) t_ns.push_back(fs.t_ns);
    mapping::RecheckFramePoses(hyps, fo, &t_ns, &ho);
  }
  // Frames the solve would drop (rotation undetermined by their own corners) are not judged.
  if (mapper.max_frame_rotation_std_deg > 0.0) {
    Accum fit_all;
    for (const Accum& a : cam_fit) fit_all.sq += a.sq, fit_all.n += a.n;
    const double sigma = std::max(fit_all.Rms() / std::sqrt(2.0), 0.05);
    for (size_t f = 0; f < held.size(); ++f) {
      if (!held[f] || !ho.frame_posed[f]) continue;
      const auto obs = mapping::FrameObservations(ho, hyps, static_cast<int>(f));
      if (mapping::PoseRotationStdDeg(obs, ho.rig_from_object[f], sigma) >
          mapper.max_frame_rotation_std_deg)
        ho.frame_posed[f] = false;
    }
  }
  const double threshold = std::max(3.0 * mapper.huber_px, 5.0 * Median(fit_rms));
  Accum all;
  std::vector<bool> posed(held.size(), false);
  for (size_t k = 0; k < hyps.detections.size(); ++k) {
    const Detection& d = hyps.detections[k];
    if (!held_det[k] || !ho.frame_posed[d.frame] || !mapping::DetectionMapped(ho, d)) continue;
    const double e = mapping::DetectionSquaredError(ho, d);
    if (e < 0 || std::sqrt(e / 4.0) > threshold) continue;
    posed[d.frame] = true;
    const double m = MetresPerPixel(ho, d);
    cam_ho[d.camera].Add(e, m);
    mk_ho[d.marker].Add(e, m);
    all.Add(e, m);
  }
  out->held_out_frames_posed = static_cast<int>(std::count(posed.begin(), posed.end(), true));
  out->held_out_rms_px = all.Rms();
  out->held_out_done = true;
  const auto fill = [&o](const Accum& fit, const Accum& h, CertificateEntry* e) {
    e->held_out_observations = h.n;
    e->held_out_fit_rms_px = fit.Rms();
    e->held_out_rms_px = h.Rms();
    e->held_out_fit_rms_m = fit.RmsM();
    e->held_out_rms_m = h.RmsM();
    if (h.n >= o.min_held_out_observations && fit.n > 0 && fit.Rms() > 0)
      e->held_out_ratio = h.Rms() / fit.Rms();
  };
  for (size_t c = 0; c < session.cameras.size(); ++c) fill(cam_fit[c], cam_ho[c], &out->cameras[c]);
  for (CertificateEntry& m : out->markers) {
    const int id = std::stoi(m.id);
    fill(mk_fit[id], mk_ho[id], &m);
  }
}

}  // namespace

const char* VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kOk:
      return "ok";
    case Verdict::kSuspect:
      return "suspect";
    case Verdict::kFailed:
      return "failed";
  }
  return "?";
}

Result<Certificate> ComputeCertificate(const DetectionSession& session, const MapperResult& result,
                                       const MapperOptions& mapper,
                                       const CertificateOptions& options,
                                       const mapping::HypothesisSet* hypotheses) {
  std::string why;
  if (!options.Check(&why)) return MakeError("certificate options: " + why);
  if (!mapper.Check(&why)) return MakeError("mapper options: " + why);
  HypothesisSet built;
  if (!hypotheses) {
    std::map<std::string, int> skipped;
    auto hyps_or =
        mapping::BuildHypotheses(session, mapper.tau_e, &skipped, mapper.geometry_threads);
    if (!hyps_or) return hyps_or.error();
    built = std::move(*hyps_or);
    mapping::DropRareMarkers(mapper.min_marker_observations, &built);
  }
  const HypothesisSet& hyps = hypotheses ? *hypotheses : built;

  Certificate c;
  const MapperSummary& s = result.summary;
  if (s.cameras.size() != session.cameras.size())
    return MakeError("the result's cameras are not the session's");
  MapState st;
  int ref_cam = -1, ref_marker = -1;
  if (!StateFromResult(session, result, hyps, &st, &ref_cam, &ref_marker, &why))
    return MakeError("the result is not of this session: " + why);
  for (const CameraReport& r : s.cameras) c.cameras.push_back({r.id, r.observations, r.rms_px});
  for (const MarkerReport& r : s.markers)
    if (r.mapped) c.markers.push_back({std::to_string(r.id), r.observations, r.rms_px});
  // The noise fits, the co-visible counts and the images posed alone run on a second thread
  // beside the held-out check (a second bundle adjustment, half of the certificate's time) when
  // options.parallel: each part is single-threaded, reads st (the held-out check a copy) and writes
  // only its own fields of c, so the certificate is the same bit for bit either way. The bundle
  // adjustment stays on this thread, whose memory the mapper's has just freed (on the second
  // thread, in a new malloc arena, it raised the peak RSS by 14 MB at 1200 frame sets). Beside
  // it the measurements take one thread fewer than the geometry's (the same result on any
  // count): the bundle adjustment, single-threaded, is the longer of the two.
  const int threads = mapping::ResolveThreads(mapper.geometry_threads);
  const auto measure = [&](int n) {
    EstimateNoise(hyps, st, n, &c);
    if (s.basin_detections >= 0) {  // the mapper's vote on this very solution
      c.basin_detections = s.basin_detections;
      c.basin_for = s.basin_for;
      c.basin_against = s.basin_against;
    } else {
      mapping::BasinCheckOptions bo;
      bo.threads = n;
      std::vector<double> own_fits;
      const mapping::BasinCheckSummary basins = mapping::CheckBasins(hyps, st, bo, &own_fits);
      c.basin_detections = basins.detections;
      c.basin_for = basins.for_solution;
      c.basin_against = basins.against_solution;
    }
    CountCoVisible(hyps, st, &c);
    FitImagesAlone(hyps, st, mapper.huber_px, n, &c);
  };
  std::future<void> measured;
  if (options.held_out && options.parallel) {
    try {
      measured = std::async(std::launch::async, measure, std::max(1, threads - 1));
    } catch (const std::system_error&) {  // no thread to be had: measured below
    }
  }
  if (!measured.valid()) measure(threads);
  if (options.held_out) {
    HeldOutCheck(session, hyps, st, ref_cam, ref_marker, mapper, options, &c);
  } else {
    c.held_out_note = "not requested";
  }
  if (measured.valid()) measured.get();  // rethrows what the thread threw
  c.final_rms_px = s.final_rms_px;
  c.judged_noise_px = std::max(c.noise_px, options.min_noise_px);
  c.rms_over_noise = c.noise_px > 0 ? s.final_rms_px / c.judged_noise_px : 0.0;
  c.frames_total = s.frames_total;
  for (const FrameSet& fs : session.frames) {
    bool any = false;
    for (const auto& cam : fs.cameras) any |= !cam.empty();
    c.frames_with_detections += any;
  }
  c.frames_posed = s.frames_posed;
  c.posed_fraction =
      c.frames_with_detections > 0 ? double(c.frames_posed) / c.frames_with_detections : 0.0;
  c.frames_dropped = std::max(0, c.frames_with_detections - c.frames_posed);
  const auto flips = s.skipped.find(certificate::kReSolvedReason);
  c.frames_flipped = flips == s.skipped.end() ? 0 : flips->second;
  certificate::Judge(result, options, &c);
  return c;
}

}  // namespace mct
