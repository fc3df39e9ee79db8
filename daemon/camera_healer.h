// tracker.auto_heal: the daemon's half of healing a bumped camera (core/tracking/camera_heal.h).
// While the bump detector keeps a camera out of the solves, the tracker thread copies that
// camera's detections with the poses the others gave (Observe) into buffers reserved up front;
// once fit_sets + validation_sets frame sets are in, the buffers are swapped with the worker's
// (O(1), one mutex) and the worker thread re-solves the camera, validates it on the later sets,
// writes the healed calibration next to the installed one and posts the result, which the
// tracker thread takes between two frame sets (TakeHealed) and applies in place
// (MultiObjectTracker::Heal): no restart, no reload, the camera re-admitted.
//
// Files: INSTALLED's folder gets STEM.healed.yaml (calibration.yaml -> calibration.healed.yaml),
// written atomically (config/atomic_file.h) with a comment header recording what was done; the
// installed calibration is never written. It holds every heal since the start or the last reload.
// Threads: Observe / TakeHealed / Reset on the tracker thread, never waiting for the worker; the
// worker catches everything (a refusal, never an exception across the thread). One job at a time;
// a refused heal is retried on new frame sets at most kMaxAttempts times per suspect episode.
// Steady state (no suspect camera): Observe reads a flag per camera, nothing else.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "config/install_file.h"  // HealedCalibrationPath
#include "core/tracking/multi_tracker.h"
#include "daemon/camera_health.h"  // HealProgress
#include "daemon/periodic_worker.h"
#include "daemon/pipeline_types.h"

namespace mct::daemon {

class CameraHealer {
 public:
  static constexpr int kMaxAttempts = 3;
  // rig: the running calibration; installed_path: the file it came from.
  CameraHealer(const CameraHealOptions& options, std::string installed_path,
               std::shared_ptr<const RigSnapshot> rig);
  ~CameraHealer();  // stops the worker
  void Start();
  void Stop();

  // After every Track(): collects the suspect camera's detections (per_camera in calibration
  // order) with summaries' poses; hands a full batch to the worker. No heap allocation.
  void Observe(const MultiObjectTracker& tracker,
               std::span<const std::vector<MarkerObservation>> per_camera,
               std::span<const TrackSummary> summaries);
  // A confirmed heal not yet applied: true once, with the camera and its new pose.
  bool TakeHealed(int* camera, Rigid3d* rig_from_camera);
  // The heal under way (tracker thread): frame sets collected of fit + validation, or solving.
  HealProgress progress() const;
  // A new calibration (reload): whatever is under way is dropped, earlier heals forgotten.
  void Reset(std::shared_ptr<const RigSnapshot> rig);

 private:
  struct Job {
    int camera = -1;
    uint64_t generation = 0;
    double baseline_px = 0.0;
    int fit_sets = 0, validation_sets = 0;
    std::vector<HealDetection> fit, validation;
  };
  void Run();  // the worker thread's, once per job handed off
  void Solve(Job* job);
  // Tracker thread (which alone replaces rig_).
  const std::string& CameraId(int c) const { return rig_->calibration.cameras[c].camera.id; }
  // Writes the installed calibration with every healed camera's pose (the running ones) and the
  // records as a comment header; returns the journal's clause (where, or why not).
  std::string WriteHealed(const Calibration& running, const std::string& running_id,
                          uint64_t generation);
  void Collect(const MultiObjectTracker& tracker, std::span<const std::vector<MarkerObservation>>,
               std::span<const TrackSummary> summaries);

  CameraHealOptions options_;
  std::string installed_path_;

  // Tracker thread only.
  int camera_ = -1;  // being collected for, or solved (-1: idle)
  bool solving_ = false;
  Job collect_;
  std::vector<int> attempts_;  // per camera, this suspect episode

  mutable std::mutex mu_;  // guards everything below
  bool busy_ = false;      // the worker owns job_ (from the hand-off to the end of its solve)
  Job job_;
  std::shared_ptr<const RigSnapshot> rig_;
  std::vector<std::optional<Rigid3d>> healed_;  // per camera: its pose since a heal
  std::vector<std::string> records_;            // one line per heal since then
  uint64_t generation_ = 0;
  bool result_ready_ = false;
  bool result_ok_ = false;
  int result_camera_ = -1;
  Rigid3d result_pose_;
  std::atomic<bool> result_flag_{false};
  PeriodicWorker worker_;  // woken per job; last: stopped before the members it uses go
};

}  // namespace mct::daemon
