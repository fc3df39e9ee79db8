#include "daemon/camera_healer.h"

#include <chrono>
#include <ctime>
#include <exception>

#include <spdlog/spdlog.h>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/install_file.h"
#include "core/base/content_id.h"
#include "core/base/input_file.h"

namespace mct::daemon {
namespace {

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

CameraHealer::CameraHealer(const CameraHealOptions& options, std::string installed_path,
                           std::shared_ptr<const RigSnapshot> rig)
    : options_(options), installed_path_(std::move(installed_path)) {
  // Room for every marker of the rig in every collected set; Observe stops adding beyond it.
  size_t markers = 0;
  for (const RigidObject& o : rig->calibration.objects) markers += o.markers.size();
  collect_.fit.reserve(markers * options_.fit_sets);
  collect_.validation.reserve(markers * options_.validation_sets);
  job_.fit.reserve(collect_.fit.capacity());
  job_.validation.reserve(collect_.validation.capacity());
  attempts_.assign(rig->calibration.cameras.size(), 0);
  healed_.assign(rig->calibration.cameras.size(), std::nullopt);
  rig_ = std::move(rig);
}

CameraHealer::~CameraHealer() { Stop(); }

void CameraHealer::Start() {
  worker_.Start("mct-heal", 0, [this] { Run(); });
}

void CameraHealer::Stop() { worker_.Stop(); }

void CameraHealer::Reset(std::shared_ptr<const RigSnapshot> rig) {
  camera_ = -1;
  solving_ = false;
  attempts_.assign(rig->calibration.cameras.size(), 0);
  std::lock_guard<std::mutex> lock(mu_);
  ++generation_;
  healed_.assign(rig->calibration.cameras.size(), std::nullopt);
  records_.clear();
  rig_ = std::move(rig);
  result_ready_ = false;
  result_flag_ = false;
}

void CameraHealer::Observe(const MultiObjectTracker& tracker,
                           std::span<const std::vector<MarkerObservation>> per_camera,
                           std::span<const TrackSummary> summaries) {
  const int n = static_cast<int>(attempts_.size());
  if (camera_ < 0) {
    for (int c = 0; c < n; ++c) {
      if (!tracker.excluded(c)) {
        attempts_[c] = 0;  // a new suspect episode starts afresh
        continue;
      }
      if (camera_ < 0 && attempts_[c] < kMaxAttempts) camera_ = c;
    }
    if (camera_ < 0) return;
    spdlog::info(
        "auto-heal: {} healing: collecting {} frame sets with the other cameras' poses ({} to "
        "re-solve it, {} later ones to confirm)",
        CameraId(camera_), options_.fit_sets + options_.validation_sets, options_.fit_sets,
        options_.validation_sets);
    collect_.camera = camera_;
    collect_.fit.clear();
    collect_.validation.clear();
    collect_.fit_sets = collect_.validation_sets = 0;
  }
  if (solving_) return;
  if (!tracker.excluded(camera_)) {  // cleared by itself (moved back): nothing to heal
    camera_ = -1;
    return;
  }
  if (camera_ < static_cast<int>(per_camera.size())) Collect(tracker, per_camera, summaries);
  if (collect_.validation_sets < options_.validation_sets) return;
  collect_.baseline_px = tracker.bump_detector().health(camera_).baseline_px;
  {
    std::lock_guard<std::mutex> lock(mu_);
    // The worker may still be on a job a reload dropped (Reset): hand off at a later set.
    if (busy_) return;
    collect_.generation = generation_;
    std::swap(collect_, job_);  // vectors swap their storage: no copy, no allocation
    busy_ = true;
  }
  worker_.Wake();
  solving_ = true;
  const int sets = options_.fit_sets + options_.validation_sets;
  spdlog::info("auto-heal: {} healing: {} of {} frame sets, re-solving", CameraId(camera_), sets,
               sets);
}

HealProgress CameraHealer::progress() const {
  HealProgress p;
  if (camera_ < 0) return p;
  p.camera = camera_;
  p.of = options_.fit_sets + options_.validation_sets;
  p.sets = solving_ ? p.of : collect_.fit_sets + collect_.validation_sets;
  p.solving = solving_;
  return p;
}

void CameraHealer::Collect(const MultiObjectTracker& tracker,
                           std::span<const std::vector<MarkerObservation>> per_camera,
                           std::span<const TrackSummary> summaries) {
  const bool fit = collect_.fit_sets < options_.fit_sets;
  std::vector<HealDetection>& out = fit ? collect_.fit : collect_.validation;
  bool any = false;
  for (int i = 0; i < tracker.size() && i < static_cast<int>(summaries.size()); ++i) {
    if (!summaries[i].has_pose) continue;
    for (const MarkerObservation& obs : per_camera[camera_]) {
      if (!tracker.object(i).HasMarker(obs.id) || out.size() == out.capacity()) continue;
      out.push_back({i, obs.id, summaries[i].rig_from_object, obs.corners});
      any = true;
    }
  }
  if (any) ++(fit ? collect_.fit_sets : collect_.validation_sets);
}

bool CameraHealer::TakeHealed(int* camera, Rigid3d* rig_from_camera) {
  if (!result_flag_.load(std::memory_order_acquire)) return false;
  std::lock_guard<std::mutex> lock(mu_);
  result_flag_ = false;
  if (!result_ready_) return false;
  result_ready_ = false;
  const int c = result_camera_;
  solving_ = false;
  camera_ = -1;
  if (!result_ok_) {
    if (c >= 0 && c < static_cast<int>(attempts_.size())) ++attempts_[c];
    return false;
  }
  *camera = c;
  *rig_from_camera = result_pose_;
  return true;
}

void CameraHealer::Run() {
  // The job's buffers are the worker's until the next hand-off, which waits for this result.
  // Nothing crosses the thread: an exception is a refusal (the camera stays out).
  const char* failed = nullptr;
  std::string what;
  try {
    Solve(&job_);
  } catch (const std::exception& e) {
    failed = "";
    what = e.what();
  } catch (...) {
    failed = "unknown exception";
  }
  if (failed) spdlog::error("auto-heal: internal error, nothing applied: {}{}", failed, what);
  std::lock_guard<std::mutex> lock(mu_);
  if (failed) {
    result_ok_ = false;
    result_camera_ = job_.camera;
    result_ready_ = job_.generation == generation_;
    result_flag_ = true;
  }
  busy_ = false;  // job_ is free for the next hand-off
}

void CameraHealer::Solve(Job* job) {
  std::shared_ptr<const RigSnapshot> rig;
  Calibration running;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (job->generation != generation_) return;  // a reload came in between
    rig = rig_;
    running = rig_->calibration;
    for (size_t c = 0; c < healed_.size(); ++c)
      if (healed_[c]) running.cameras[c].rig_from_camera = *healed_[c];
  }
  const int c = job->camera;
  const std::string& id = running.cameras[c].camera.id;
  const auto t0 = std::chrono::steady_clock::now();
  const CameraHealSummary s = HealCamera(running, c, job->fit, job->fit_sets, job->validation,
                                         job->validation_sets, job->baseline_px, options_);
  const double solve_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::string written;
  if (!s.ok) {
    spdlog::warn("auto-heal: {} not healed: {}; it stays out of the poses", id, s.why);
  } else {
    running.cameras[c].rig_from_camera = s.rig_from_camera;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (job->generation != generation_) return;
      healed_[c] = s.rig_from_camera;
      records_.push_back(fmt::format(
          "{} {} moved {:.2f} mm, {:.3f} deg; corner residual {:.3f} -> {:.3f} px (baseline {:.3f} "
          "px); re-solved from {} frame sets ({} detections, {} rejected), confirmed on {} later "
          "ones; rig_from_camera was q [{:.9f}, {:.9f}, {:.9f}, {:.9f}] t [{:.6f}, {:.6f}, {:.6f}]",
          UtcNow(), id, s.moved_m * 1e3, s.turned_deg, s.before_px, s.after_px, s.baseline_px,
          job->fit_sets, s.fit_detections, s.rejected, job->validation_sets,
          rig->calibration.cameras[c].rig_from_camera.rotation.w(),
          rig->calibration.cameras[c].rig_from_camera.rotation.x(),
          rig->calibration.cameras[c].rig_from_camera.rotation.y(),
          rig->calibration.cameras[c].rig_from_camera.rotation.z(),
          rig->calibration.cameras[c].rig_from_camera.translation.x(),
          rig->calibration.cameras[c].rig_from_camera.translation.y(),
          rig->calibration.cameras[c].rig_from_camera.translation.z()));
    }
    written = WriteHealed(running, rig->calibration_id, job->generation);
    spdlog::warn(
        "auto-heal: {} healed: moved {:.1f} mm, {:.2f} deg; corner residual {:.2f} -> {:.2f} px "
        "(baseline {:.2f} px) on {} later frame sets, re-solved from {} ({} detections, {:.0f} "
        "ms); used in the poses again from the next frame set; {}",
        id, s.moved_m * 1e3, s.turned_deg, s.before_px, s.after_px, s.baseline_px,
        job->validation_sets, job->fit_sets, s.fit_detections, solve_ms, written);
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (job->generation != generation_) return;
  result_ok_ = s.ok;
  result_camera_ = c;
  result_pose_ = s.rig_from_camera;
  result_ready_ = true;
  result_flag_.store(true, std::memory_order_release);
}

std::string CameraHealer::WriteHealed(const Calibration& running, const std::string& running_id,
                                      uint64_t generation) {
  const std::string out = HealedCalibrationPath(installed_path_);
  // The installed file as it is now, all its objects (the running one holds the tracked ones).
  auto bytes = ReadInputFile(installed_path_, kMaxConfigFileBytes);
  if (!bytes.ok()) return "not written: " + bytes.error().message;
  if (ContentId(*bytes) != running_id)
    return "not written: " + installed_path_ + " changed since it was loaded (reload it first)";
  auto cal = ParseCalibration(installed_path_, *bytes);
  if (!cal.ok()) return "not written: " + cal.error().message;
  std::string header = "# Healed by mctrackd (tracker.auto_heal) from " + installed_path_ +
                       "\n# (calibration " + running_id +
                       ", unchanged): each camera re-solved with the object map and the other\n"
                       "# cameras fixed, so the rig frame is the installed one (rig_frame: kept). "
                       "`mctrack install-healed`\n# installs it (refused once " +
                       installed_path_ + " is no longer that calibration).\n" + kHealedFromLine +
                       running_id + "\n# Heals:\n";
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (generation != generation_) return "not written: the calibration was reloaded meanwhile";
    for (size_t c = 0; c < healed_.size(); ++c) {
      if (!healed_[c]) continue;
      const int k = cal->CameraIndex(running.cameras[c].camera.id);
      if (k < 0) return "not written: camera " + running.cameras[c].camera.id + " not in the file";
      cal->cameras[k].rig_from_camera = *healed_[c];
    }
    for (const std::string& r : records_) header += kHealRecordLine + r + "\n";
  }
  cal->rig_frame_kept = true;
  if (Status st = WriteFileAtomic(out, header + CalibrationToYaml(*cal)); !st.ok())
    return "not written: " + st.error().message;
  return "written to " + out + " (the installed " + installed_path_ + " unchanged)";
}

}  // namespace mct::daemon
