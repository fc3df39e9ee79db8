#include "daemon/status.h"

#include <fmt/format.h>

#include "capture/source/camera_source.h"
#include "mctrack/camera_status_t.hpp"
#include "mctrack/camera_sync_t.hpp"
#include "mctrack/tracker_status_t.hpp"

namespace mct::daemon {

StatusReporter::StatusReporter(const DaemonOptions* options, CameraGroup* cameras,
                               TrackingStage* tracking,
                               const std::vector<std::unique_ptr<DetectionWorker>>* workers,
                               const BoundedQueue<CameraDetections>* detections,
                               Publisher* publisher)
    : options_(options),
      cameras_(cameras),
      tracking_(tracking),
      workers_(workers),
      detections_(detections),
      publisher_(publisher),
      last_frames_(cameras->num_cameras(), 0) {}

bool StatusReporter::AllStreaming() const {
  for (int k = 0; k < cameras_->num_cameras(); ++k)
    if (cameras_->camera(k).state() != capture::SourceState::kStreaming) return false;
  return true;
}

std::string StatusReporter::Publish(int64_t period_ns) {
  const double period_s = period_ns * 1e-9;
  mctrack::tracker_status_t m;
  m.utime = MonotonicToUnixUs(MonotonicNowNs());
  m.calibration_id = tracking_->snapshot()->calibration_id;
  const auto solve = tracking_->solve_us().TakeWindow();
  m.solve_us_p50 = static_cast<float>(solve.p50);
  m.solve_us_p99 = static_cast<float>(solve.p99);
  const auto& tc = tracking_->counters();
  int streaming = 0;
  int queued_frames = 0;
  mctrack::camera_sync_t sync;
  sync.grouping = tracking_->grouping() == capture::FrameSetGrouping::kNearest
                      ? mctrack::camera_sync_t::NEAREST
                      : mctrack::camera_sync_t::TRIGGER;
  std::string skews;  // the status line's "cam0 +0.0 cam1 +5.1" (mean skew, ms)
  for (int k = 0; k < cameras_->num_cameras(); ++k) {
    capture::CameraSource& src = cameras_->camera(k);
    DetectionWorker& w = *(*workers_)[k];
    mctrack::camera_status_t c;
    c.camera_id = src.config().camera_id;
    const capture::SourceState st = src.state();
    c.state = st == capture::SourceState::kStreaming ? mctrack::camera_status_t::OK
              : st == capture::SourceState::kError   ? mctrack::camera_status_t::ERROR
                                                     : mctrack::camera_status_t::STOPPED;
    streaming += st == capture::SourceState::kStreaming;
    const uint64_t frames = w.frames();
    c.fps = static_cast<float>((frames - last_frames_[k]) / period_s);
    last_frames_[k] = frames;
    const capture::SourceCounters sc = src.counters();
    c.frames = static_cast<int64_t>(sc.frames_captured);
    c.drops = static_cast<int64_t>(sc.pool.dropped_oldest + sc.pool.no_free_buffer +
                                   sc.trigger_overruns + sc.frames_lost);
    c.late_frames = static_cast<int64_t>(tc.missing[k].load());
    const auto det = w.detection_ms().TakeWindow();
    c.detection_ms_p50 = static_cast<float>(det.p50);
    c.detection_ms_p99 = static_cast<float>(det.p99);
    queued_frames += src.frames().queued();
    m.cameras.push_back(c);
    const SkewStats sk = tracking_->TakeSkew(k);
    sync.camera_ids.push_back(c.camera_id);
    sync.sets.push_back(sk.sets);
    sync.skew_ms_mean.push_back(static_cast<float>(sk.mean_ms));
    sync.skew_ms_max_abs.push_back(static_cast<float>(sk.max_abs_ms));
    skews += fmt::format("{}{} {:+.1f}", skews.empty() ? "" : " ", c.camera_id, sk.mean_ms);
  }
  m.num_cameras = static_cast<int16_t>(m.cameras.size());
  m.queue_names = {"frames", "detections"};
  m.queue_depths = {queued_frames, detections_->size()};
  m.num_queues = 2;
  m.objects_configured = static_cast<int16_t>(options_->objects.size());
  m.objects_tracked = static_cast<int16_t>(tc.objects_tracking.load());
  publisher_->PublishStatus(m);
  sync.utime = m.utime;
  sync.num_cameras = m.num_cameras;
  sync.frames_replaced = static_cast<int64_t>(tc.frames_replaced.load());
  publisher_->PublishSync(sync);
  const uint64_t sets = tc.sets.load();
  const double rate = (sets - last_sets_) / period_s;
  last_sets_ = sets;
  const std::string health = tracking_->CameraHealthText();  // bumped cameras, if any
  return fmt::format(
      "tracking {}/{} objects; {}/{} cameras streaming; {:.1f} frame sets/s; "
      "solve p50 {:.0f} us; calibration {}; skew ms ({}) {}{}{}",
      m.objects_tracked, m.objects_configured, streaming, m.num_cameras, rate, solve.p50,
      m.calibration_id.substr(0, 8),
      sync.grouping == mctrack::camera_sync_t::NEAREST ? "free-running" : "triggered", skews,
      health.empty() ? "" : "; ", health);
}

}  // namespace mct::daemon
