#include "daemon/detection_worker.h"

#include <pthread.h>
#include <sched.h>

#include <cstdlib>
#include <cstring>

#include <spdlog/spdlog.h>

namespace mct::daemon {

Result<std::unique_ptr<DetectionWorker>> DetectionWorker::Create(
    const DetectionWorkerOptions& options, capture::CameraSource* source,
    BoundedQueue<CameraDetections>* out, const PredictionBoard* predictions, SnapshotFn snapshot) {
  TrackingDetectorOptions to;
  to.full_frame_every_n = options.roi_search ? options.full_frame_every_n : 1;
  to.full_frame_phase =
      to.full_frame_every_n > 0 ? options.full_frame_phase % to.full_frame_every_n : 0;
  auto detector = TrackingDetector::Create(options.markers, to);
  if (!detector.ok()) return detector.error();
  std::unique_ptr<DetectionWorker> w(new DetectionWorker());
  w->options_ = options;
  w->source_ = source;
  w->out_ = out;
  w->predictions_ = predictions;
  w->snapshot_ = std::move(snapshot);
  w->detector_ = std::move(*detector);
  return w;
}

DetectionWorker::~DetectionWorker() { Stop(); }

void DetectionWorker::Start() {
  quit_ = false;
  heartbeat_ns_ = capture::MonotonicNowNs();
  thread_ = std::thread([this] { Run(); });
}

void DetectionWorker::Stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
}

void DetectionWorker::ApplyThreadSettings() {
  const std::string& id = source_->config().camera_id;
  if (options_.cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(*options_.cpu, &set);
    if (int e = pthread_setaffinity_np(pthread_self(), sizeof(set), &set); e != 0)
      spdlog::warn("{}: cannot pin the detection thread to cpu {}: {}", id, *options_.cpu,
                   std::strerror(e));
  }
  if (options_.rt_priority) {
    sched_param sp{};
    sp.sched_priority = *options_.rt_priority;
    if (int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0)
      spdlog::warn("{}: cannot set SCHED_FIFO priority {}: {} (LimitRTPRIO / CAP_SYS_NICE)", id,
                   *options_.rt_priority, std::strerror(e));
  }
}

void DetectionWorker::Run() {
  ApplyThreadSettings();
  capture::FramePool& pool = source_->frames();
  CameraDetections item;
  while (!quit_.load(std::memory_order_relaxed)) {
    heartbeat_ns_.store(capture::MonotonicNowNs(), std::memory_order_relaxed);
    capture::FrameHandle frame = pool.PopFor(20'000'000);
    if (!frame) {
      // A stopped pool (camera in error / being restarted) returns at once: do not spin.
      if (pool.stopped()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    const std::shared_ptr<const RigSnapshot> rig = snapshot_();
    const capture::FrameMetadata& meta = frame.meta();
    const int64_t t0 = capture::MonotonicNowNs();
    item.camera = options_.camera;
    item.sequence = meta.sequence;
    item.source_frame = meta.source_frame;
    item.trigger_ns = meta.trigger_ns;
    item.arrival_ns = meta.arrival_ns;
    // Tracking mode: search where the tracker expects the markers (none: full frame).
    quads_.clear();
    if (options_.roi_search) {
      const int64_t for_t = predictions_->Read(options_.camera, &quads_);
      if (std::llabs(for_t - meta.trigger_ns) > options_.frame_period_ns * 3 / 2) quads_.clear();
    }
    TrackingDetectSummary summary;
    detector_->Detect(frame.image(), &rig->camera(options_.camera), quads_, &item.markers,
                      &summary);
    item.full_frame = summary.full_frame;
    frame.Reset();  // the buffer is free for the camera again
    item.detect_done_ns = capture::MonotonicNowNs();
    detection_ms_.Add((item.detect_done_ns - t0) * 1e-6);
    last_frame_ns_.store(item.detect_done_ns, std::memory_order_relaxed);
    frames_.fetch_add(1, std::memory_order_relaxed);
    if (item.full_frame) full_frames_.fetch_add(1, std::memory_order_relaxed);
    out_->Push(std::move(item));
  }
}

}  // namespace mct::daemon
