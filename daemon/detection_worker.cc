#include "daemon/detection_worker.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <span>

#include <spdlog/spdlog.h>

#include "daemon/recorder.h"
#include "daemon/thread_settings.h"

namespace mct::daemon {

Result<std::unique_ptr<DetectionWorker>> DetectionWorker::Create(
    const DetectionWorkerOptions& options, capture::CameraSource* source,
    BoundedQueue<CameraDetections>* out, const PredictionBoard* predictions, Discovery* discovery,
    SnapshotFn snapshot, DetectionGate* gate, const Recorder* recorder) {
  TrackingDetectorOptions to = options.tracking;
  to.defer_full_frame = discovery != nullptr && options.roi_search;
  if (!options.roi_search) to.full_frame_every_n = 1;
  to.full_frame_phase = to.full_frame_every_n > 0 ? to.full_frame_phase % to.full_frame_every_n : 0;
  auto detector = TrackingDetector::Create(options.markers, to);
  if (!detector.ok()) return detector.error();
  std::unique_ptr<DetectionWorker> w(new DetectionWorker());
  w->options_ = options;
  w->source_ = source;
  w->out_ = out;
  w->predictions_ = predictions;
  w->discovery_ = to.defer_full_frame ? discovery : nullptr;
  w->snapshot_ = std::move(snapshot);
  w->gate_ = gate;
  w->recorder_ = recorder;
  w->detector_ = std::move(*detector);
  w->tracking_options_ = to;
  w->response_gamma_ = options.markers.edge_lines.response_gamma;
  w->quads_.reserve(64);  // predicted + discovered markers of one frame: no growth per frame
  w->found_.reserve(64);
  return w;
}

DetectionWorker::~DetectionWorker() { Stop(); }

void DetectionWorker::Start() {
  quit_ = false;
  heartbeat_ns_ = MonotonicNowNs();
  thread_ = std::thread([this] { Run(); });
}

void DetectionWorker::Stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
}

void DetectionWorker::Run() {
  ApplyThreadSettings(source_->config().camera_id + " detection thread",
                      "mct-det-" + source_->config().camera_id, options_.cpu, options_.rt_priority);
  capture::FramePool& pool = source_->frames();
  CameraDetections item;
  while (!quit_.load(std::memory_order_relaxed)) {
    heartbeat_ns_.store(MonotonicNowNs(), std::memory_order_relaxed);
    capture::FrameHandle frame = pool.PopFor(20'000'000);
    const int64_t popped = MonotonicNowNs();
    if (!frame) {
      // A stopped pool (camera in error / being restarted) returns at once: do not spin.
      if (pool.stopped()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    // Stopping while waiting for a slot (`threads`): the frame is dropped with the thread.
    if (!gate_->Enter(quit_, &heartbeat_ns_, MonotonicNowNs)) break;
    if (options_.max_frame_age_ns > 0 &&
        MonotonicNowNs() - frame.meta().trigger_ns > options_.max_frame_age_ns) {
      const DetectionGate::Held held{gate_};
      stale_.fetch_add(1, std::memory_order_relaxed);
      frame.Reset();  // the buffer is free for the camera again; the next frame is newer
      continue;
    }
    const std::shared_ptr<const RigSnapshot> rig = Snapshot();
    if (!options_.response_gamma && rig->generation != response_generation_) FollowResponse(*rig);
    // What Push swapped back is an empty shell, unless it was a dropped item: refill the shell
    // with recycled storage (bounded_queue.h).
    if (!item.has_storage()) out_->TakeSpare(&item);
    const capture::FrameMetadata& meta = frame.meta();
    const int64_t t0 = MonotonicNowNs();  // detection time excludes the slot wait
    item.camera = options_.camera;
    item.sequence = meta.sequence;
    item.source_frame = meta.source_frame;
    item.trigger_ns = meta.trigger_ns;
    item.arrival_ns = meta.arrival_ns;
    item.frame_popped_ns = popped;
    item.detect_start_ns = t0;
    // Read after the slot wait, so that a capped camera gets the newest prediction.
    const bool carried = ReadPredictions(meta.trigger_ns, *rig);
    item.rig_generation = rig->generation;
    // From the tracker (the rest: discovered). A previous calibration's tracker predicted
    // them, not the one that will solve this set: it starts cold and needs every hypothesis.
    const size_t predicted = carried ? 0 : quads_.size();
    if (discovery_ && !quads_.empty()) AddDiscovered(meta.trigger_ns);
    TrackingDetectSummary summary;
    const Camera& camera = rig->camera(options_.camera);
    {
      const DetectionGate::Held held{gate_};
      // Tracking mode: search where the tracker expects the markers (none: full frame). Without
      // it the predictions still tell which markers need no IPPE hypotheses.
      const std::span<const PredictedQuad> search = options_.roi_search
                                                        ? std::span<const PredictedQuad>(quads_)
                                                        : std::span<const PredictedQuad>();
      detector_->Detect(frame.image(), &camera, search, &item.markers, &summary);
      item.full_frame = summary.full_frame;
      SolveUnpredicted(*rig, camera, predicted, &item);
    }
    // A recording or snapshot is running: the image goes with the detections (one copy, after
    // the detection so that the pose does not wait for it); otherwise no copy and none kept.
    if (recorder_ && recorder_->WantImage(options_.camera))
      frame.image().copyTo(item.image);
    else if (!item.image.empty())
      item.image.release();
    item.detect_done_ns = MonotonicNowNs();
    detection_ms_.Add((item.detect_done_ns - t0) * 1e-6);
    last_frame_ns_.store(item.detect_done_ns, std::memory_order_relaxed);
    frames_.fetch_add(1, std::memory_order_relaxed);
    if (item.full_frame) full_frames_.fetch_add(1, std::memory_order_relaxed);
    refined_.fetch_add(summary.refined, std::memory_order_relaxed);
    if (!item.full_frame)
      region_found_.fetch_add(summary.found_predicted - summary.refined, std::memory_order_relaxed);
    out_->Push(std::move(item));
    // After the push: the copy for the background search is off the latency path.
    if (summary.full_frame_due &&
        discovery_->Submit(options_.camera, frame.image(), rig, meta.trigger_ns))
      background_.fetch_add(1, std::memory_order_relaxed);
    frame.Reset();  // the buffer is free for the camera again
  }
}

void DetectionWorker::FollowResponse(const RigSnapshot& rig) {
  response_generation_ = rig.generation;
  const double g = rig.calibration.cameras[rig.calibration_index[options_.camera]].response_gamma;
  if (g == response_gamma_) return;
  // The corner estimator's response table is part of the detector's options: a new detector
  // (allocates; only on a reload that changed it). Its tracking counters start again.
  MarkerDetectorOptions m = options_.markers;
  m.edge_lines.response_gamma = g;
  auto d = TrackingDetector::Create(m, tracking_options_);
  if (!d.ok()) {
    spdlog::error("{}: response gamma {} of the calibration not applied: {}",
                  source_->config().camera_id, g, d.error().message);
    return;
  }
  detector_ = std::move(*d);
  spdlog::info("{}: corner estimator response gamma {} -> {} (the calibration's)",
               source_->config().camera_id, response_gamma_, g);
  response_gamma_ = g;
}

std::shared_ptr<const RigSnapshot> DetectionWorker::Snapshot() {
  if (!options_.snapshot_version) return snapshot_();
  return rig_.Get(options_.snapshot_version, snapshot_);
}

namespace {

// Corners scaled by `factor` about their centre (a region grown for an uncertain position).
std::array<Eigen::Vector2d, 4> Grown(const std::array<Eigen::Vector2d, 4>& c, double factor) {
  const Eigen::Vector2d centre = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  std::array<Eigen::Vector2d, 4> out;
  for (int i = 0; i < 4; ++i) out[i] = centre + factor * (c[i] - centre);
  return out;
}

// Whether one of the first n quads predicts marker id.
bool Predicted(const std::vector<PredictedQuad>& quads, size_t n, int id) {
  return std::any_of(quads.begin(), quads.begin() + static_cast<std::ptrdiff_t>(n),
                     [id](const PredictedQuad& q) { return q.id == id; });
}

}  // namespace

// Under load the tracker can fall a few frames behind the cameras. Searching the full frame
// then (5-10x a region search) would put it further behind, until every camera searches full
// frames at a fraction of the rate; so a late prediction is still used, its quads grown about
// their centres by half a quad per period of lateness, and only a very old one is dropped.
bool DetectionWorker::ReadPredictions(int64_t trigger_ns, const RigSnapshot& rig) {
  bool carried = false;
  const int64_t for_t = predictions_->Read(options_.camera, rig.generation,
                                           rig.regions_from_generation, &quads_, &carried);
  if (quads_.empty()) return false;
  const double late =
      std::llabs(for_t - trigger_ns) / static_cast<double>(options_.frame_period_ns);
  if (late <= 1.5) return carried;
  if (late > options_.max_late_periods) {
    quads_.clear();
    old_predictions_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  const double grow = 1.0 + 0.5 * (late - 1.0);
  for (PredictedQuad& q : quads_) {
    q.corners = Grown(q.corners, grow);
    q.precise = false;  // places a region only
  }
  late_predictions_.fetch_add(1, std::memory_order_relaxed);
  return carried;
}

// IPPE for the markers no tracker prediction covered: their object is not tracked (or they are
// new to it), so the tracker's cold start will need them; solved here, in parallel across the
// cameras, instead of one after another on the tracker thread. Tracked markers need none, and
// while every marker is tracked the vector stays empty (no allocation per frame; the tracker
// reads a short vector as "none given").
void DetectionWorker::SolveUnpredicted(const RigSnapshot& rig, const Camera& camera,
                                       size_t predicted, CameraDetections* item) const {
  item->hypotheses.clear();
  for (size_t j = 0; j < item->markers.size(); ++j) {
    const MarkerObservation& m = item->markers[j];
    if (Predicted(quads_, predicted, m.id)) continue;
    const double size = rig.MarkerSize(m.id);
    if (!(size > 0.0)) continue;
    item->hypotheses.resize(item->markers.size());
    item->hypotheses[j] = SolveMarkerPose(camera, m.corners, size);
  }
}

// Markers the last background search found that no prediction covers (a new object, a marker
// the tracker does not predict yet) become one-off regions: their corners as found, a frame or
// two old, so grown by half around their centre. Results older than 3 periods are dropped.
void DetectionWorker::AddDiscovered(int64_t trigger_ns) {
  int64_t found_t = 0;
  if (!discovery_->TakeResult(options_.camera, &found_, &found_t)) return;
  if (std::llabs(trigger_ns - found_t) > 3 * options_.frame_period_ns) return;
  const size_t predicted = quads_.size();
  for (const MarkerObservation& m : found_) {
    if (Predicted(quads_, predicted, m.id)) continue;
    quads_.push_back({m.id, Grown(m.corners, 1.5), /*precise=*/false});
    discovered_.fetch_add(1, std::memory_order_relaxed);
  }
}

}  // namespace mct::daemon
