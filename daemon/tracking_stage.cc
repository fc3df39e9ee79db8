#include "daemon/tracking_stage.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>

#include <spdlog/spdlog.h>

#include "capture/source/camera_source.h"
#include "daemon/node_messages.h"
#include "daemon/recorder.h"
#include "daemon/thread_settings.h"

namespace mct::daemon {

TrackingStage::TrackingStage(const TrackingStageOptions& options, int num_cameras)
    : options_(options),
      assembler_(options.assembler),
      expected_(options.assembler.num_cameras),
      counters_(num_cameras) {
  for (auto& e : expected_) e.store(true, std::memory_order_relaxed);
}

void TrackingStage::SetCameraExpected(int k, bool expected) {
  if (k < 0 || k >= static_cast<int>(expected_.size()) ||
      expected_[k].exchange(expected, std::memory_order_relaxed) == expected)
    return;
  expected_changed_.store(true, std::memory_order_release);
}

Result<std::unique_ptr<TrackingStage>> TrackingStage::Create(const TrackingStageOptions& options,
                                                             std::shared_ptr<const RigSnapshot> rig,
                                                             BoundedQueue<CameraDetections>* in,
                                                             Publisher* publisher,
                                                             PredictionBoard* predictions) {
  std::string why;
  if (!options.assembler.Check(&why)) return MakeError(why);
  auto tracker = MultiObjectTracker::Create(rig->calibration, options.tracker);
  if (!tracker.ok()) return tracker.error();
  std::unique_ptr<TrackingStage> s(
      new TrackingStage(options, static_cast<int>(rig->calibration_index.size())));
  s->in_ = in;
  s->publisher_ = publisher;
  s->predictions_ = predictions;
  s->tracker_ = std::make_unique<MultiObjectTracker>(std::move(*tracker));
  s->health_ = std::make_unique<CameraHealthReporter>(publisher);
  s->health_->Reset(*rig);
  if (options.tracker.auto_heal && options.tracker.bump_detector.enabled)
    s->healer_ =
        std::make_unique<CameraHealer>(options.tracker.heal, options.calibration_path, rig);
  s->rig_ = rig;
  s->active_rig_ = rig;
  s->per_camera_.resize(rig->calibration.cameras.size());
  s->per_camera_hypotheses_.resize(rig->calibration.cameras.size());
  // They trade storage with each camera's detections (ProcessSet), which then go back for reuse.
  for (auto& v : s->per_camera_) v.reserve(CameraDetections::kReservedMarkers);
  for (auto& v : s->per_camera_hypotheses_) v.reserve(CameraDetections::kReservedMarkers);
  s->last_pose_.resize(rig->calibration.objects.size());
  s->camera_offset_ns_.assign(rig->calibration.cameras.size(), 0);
  s->next_frame_ns_.assign(rig->calibration_index.size(), 0);
  s->sets_.reserve(options.assembler.max_pending_sets + 1);  // the most one Add emits
  return s;
}

TrackingStage::~TrackingStage() { Stop(); }

void TrackingStage::SetCameraNodes(const CameraNodes* nodes) {
  const int remote = options_.first_remote_camera < 0
                         ? 0
                         : options_.assembler.num_cameras - options_.first_remote_camera;
  Publisher* p = publisher_;
  routes_ = std::make_unique<PredictionRoutes>(
      remote, nodes, [p](const std::string& id) { return p->PredictionsRoute(id); });
}

void TrackingStage::Start() {
  quit_ = false;
  start_ns_ = MonotonicNowNs();
  counters_.heartbeat_ns = start_ns_;
  if (healer_) healer_->Start();
  thread_ = std::thread([this] { Run(); });
}

void TrackingStage::Stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
  if (healer_) healer_->Stop();
}

Status TrackingStage::Replace(std::shared_ptr<const RigSnapshot> rig) {
  auto tracker = MultiObjectTracker::Create(rig->calibration, options_.tracker);
  if (!tracker.ok()) return tracker.error();
  std::lock_guard<std::mutex> lock(rig_mu_);
  pending_tracker_ = std::make_unique<MultiObjectTracker>(std::move(*tracker));
  pending_rig_ = rig;
  rig_ = std::move(rig);
  rig_version_.fetch_add(1, std::memory_order_release);
  return OkStatus();
}

bool TrackingStage::DetectedUnderPending(const capture::AssembledSet<CameraDetections>& set) const {
  uint64_t generation = 0;
  {
    std::lock_guard<std::mutex> lock(rig_mu_);
    if (!pending_rig_) return false;
    generation = pending_rig_->generation;
  }
  bool any = false;
  for (const auto& slot : set.items) {
    if (!slot) continue;
    if (slot->rig_generation != generation) return false;
    any = true;
  }
  return any;
}

// The new tracker (cold: every object starts as at start) from this set on.
void TrackingStage::SwitchRig() {
  switch_pending_ = false;
  std::lock_guard<std::mutex> lock(rig_mu_);
  if (!pending_tracker_) return;
  tracker_ = std::move(pending_tracker_);
  active_rig_ = std::move(pending_rig_);
  last_pose_.assign(active_rig_->calibration.objects.size(), Rigid3d());
  per_camera_.resize(active_rig_->calibration.cameras.size());
  per_camera_hypotheses_.resize(active_rig_->calibration.cameras.size());
  camera_offset_ns_.assign(active_rig_->calibration.cameras.size(), 0);
  health_->Reset(*active_rig_);  // the new tracker's detector learns anew
  if (healer_) healer_->Reset(active_rig_);
}

std::shared_ptr<const RigSnapshot> TrackingStage::snapshot() const {
  std::lock_guard<std::mutex> lock(rig_mu_);
  return rig_;
}

void TrackingStage::MaybeHang() {
  if (options_.test_stall_ns > 0 && !stalled_ &&
      MonotonicNowNs() - start_ns_ >= options_.test_stall_after_ns) {
    stalled_ = true;
    spdlog::warn("MCTRACKD_TEST_STALL: the tracker thread stalls for {} ms (fault injection)",
                 options_.test_stall_ns / 1'000'000);
    // In 10 ms steps, honouring Stop() like the hang below.
    const int64_t until = MonotonicNowNs() + options_.test_stall_ns;
    while (!quit_.load() && MonotonicNowNs() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (options_.test_hang_after_ns <= 0) return;
  if (MonotonicNowNs() - start_ns_ < options_.test_hang_after_ns) return;
  spdlog::warn("MCTRACKD_TEST_HANG_AFTER_S: the tracker thread hangs now (fault injection)");
  // Hang without progress but still honour Stop(), so SIGTERM keeps working.
  while (!quit_.load()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
}

void TrackingStage::Run() {
  ApplyThreadSettings("tracker thread", "mct-tracker", std::nullopt, options_.rt_priority);
  CameraDetections item;
  while (!quit_.load(std::memory_order_relaxed)) {
    MaybeHang();
    const bool got = in_->PopFor(&item, 5'000'000);
    const int64_t now = MonotonicNowNs();
    counters_.heartbeat_ns.store(now, std::memory_order_relaxed);
    if (!switch_pending_) {
      std::lock_guard<std::mutex> lock(rig_mu_);
      if (pending_tracker_) {  // a reload: switch at the first set detected under it
        switch_pending_ = true;
        switch_since_ns_ = now;
      }
    }
    // No set made under the new calibration within kMaxSwitchWaitNs (no frames, a camera whose
    // detection thread is stuck): switched anyway, as before generations existed.
    if (switch_pending_ && now - switch_since_ns_ > kMaxSwitchWaitNs) SwitchRig();
    sets_.clear();
    // Sets waiting only for a camera now known gone go out at once (at most the pending ones:
    // with Add's below no more than sets_'s reserve).
    if (expected_changed_.exchange(false, std::memory_order_acquire))
      for (int k = 0; k < static_cast<int>(expected_.size()); ++k)
        assembler_.SetExpected(k, expected_[k].load(std::memory_order_relaxed), &sets_);
    const uint64_t late_before = assembler_.counters().late_items;
    if (got) {
      if (options_.publish_detections)
        publisher_->PublishDetections(active_rig_->camera(item.camera).id, item);
      item.queue_popped_ns = now;
      capture::FrameSetItem<CameraDetections> fi;
      fi.camera_index = item.camera;
      fi.trigger_ns = item.trigger_ns;
      std::swap(fi.payload, item);
      const int camera = fi.camera_index;
      assembler_.Add(std::move(fi), now, &sets_);
      if (assembler_.counters().late_items != late_before && camera >= 0 &&
          camera < static_cast<int>(counters_.late.size()))
        counters_.late[camera].fetch_add(1, std::memory_order_relaxed);
      // A discarded item (late, duplicate) is still in fi: its storage goes back for reuse.
      if (fi.payload.has_storage()) in_->GiveBack(&fi.payload);
    } else {
      assembler_.Poll(now, &sets_);
    }
    late_items_.fetch_add(assembler_.counters().late_items - late_before,
                          std::memory_order_relaxed);
    counters_.frames_replaced.store(assembler_.counters().replaced_items,
                                    std::memory_order_relaxed);
    for (auto& set : sets_) {
      // A recording / snapshot takes the set's images and copies its markers (recorder.h)
      // before ProcessSet trades the markers' storage away: moves and copies only, no waiting.
      if (recorder_) recorder_->OnSet(set);
      if (switch_pending_ && DetectedUnderPending(set)) SwitchRig();
      ProcessSet(set);
      // Storage back: each camera's detections to the detection threads, the set to the
      // assembler (docs/daemon.md, "heap use per frame").
      for (auto& slot : set.items)
        if (slot) in_->GiveBack(&*slot);
      assembler_.Recycle(std::move(set));
    }
  }
}

void TrackingStage::ProcessSet(capture::AssembledSet<CameraDetections>& set) {
  const RigSnapshot& rig = *active_rig_;
  const int num_cams = static_cast<int>(rig.calibration_index.size());
  for (auto& v : per_camera_) v.clear();
  for (auto& v : per_camera_hypotheses_) v.clear();
  int64_t detection_done = 0, first_arrival = INT64_MAX, last_arrival = 0;
  int critical = -1;  // the camera whose detections came last (MCTRACKD_TEST_TRACE)
  int64_t critical_popped = 0;
  int64_t seq = -1;
  // The set's time: the trigger's, or for free-running cameras the mean of their frame times.
  const int64_t t_ns = options_.assembler.grouping == capture::FrameSetGrouping::kNearest
                           ? set.MeanTimeNs()
                           : set.trigger_ns;
  std::fill(camera_offset_ns_.begin(), camera_offset_ns_.end(), 0);
  // A camera alone in its set has skew 0 by definition: only sets of two or more are counted.
  const bool count_skew = num_cams - static_cast<int>(set.missing.size()) >= 2;
  for (int k = 0; k < num_cams; ++k) {
    auto& slot = set.items[k];
    if (!slot) {
      counters_.missing[k].fetch_add(1, std::memory_order_relaxed);
      next_frame_ns_[k] = 0;
      continue;
    }
    const int64_t skew = set.camera_trigger_ns[k] - t_ns;
    camera_offset_ns_[rig.calibration_index[k]] = skew;
    next_frame_ns_[k] = set.camera_trigger_ns[k] + options_.assembler.frame_period_ns;
    if (count_skew) RecordSkew(&counters_.skew[k], skew);
    if (seq < 0) seq = static_cast<int64_t>(slot->sequence);
    if (slot->detect_done_ns >= detection_done) {
      critical = k;
      critical_popped = slot->queue_popped_ns;
    }
    detection_done = std::max(detection_done, slot->detect_done_ns);
    if (slot->arrival_ns > 0) {
      first_arrival = std::min(first_arrival, slot->arrival_ns);
      last_arrival = std::max(last_arrival, slot->arrival_ns);
    }
    std::swap(per_camera_[rig.calibration_index[k]], slot->markers);
    // IPPE hypotheses are of the calibration the detection thread had (its camera, its marker
    // sizes): from another one (a set of both, around a reload) the tracker solves its own.
    if (slot->rig_generation != rig.generation) slot->hypotheses.clear();
    std::swap(per_camera_hypotheses_[rig.calibration_index[k]], slot->hypotheses);
  }
  // No frame with an arrival stamp: the message carries the exposure time instead (docs/lcm.md).
  const bool arrived = first_arrival != INT64_MAX;
  const int64_t arrival_ns = arrived ? first_arrival : t_ns;
  const int64_t t0 = MonotonicNowNs();
  tracker_->Track(per_camera_, per_camera_hypotheses_, camera_offset_ns_, t_ns, &summaries_);
  const int64_t solved = MonotonicNowNs();
  solve_us_.Add((solved - t0) * 1e-3);
  if (healer_) {  // O(1) unless a camera is suspect: then its detections are copied
    healer_->Observe(*tracker_, per_camera_, summaries_);
    int camera = -1;
    Rigid3d healed;
    // Only while the camera is still suspect: one that came back by itself (cleared while the
    // worker solved) keeps its calibrated pose.
    if (healer_->TakeHealed(&camera, &healed)) {
      if (tracker_->bump_detector().suspect(camera)) {
        tracker_->Heal(camera, healed);  // from the next set on, the camera in the solves again
        health_->Healed(camera);
      } else {
        spdlog::warn(
            "auto-heal: {} cleared by itself before its heal was applied: not applied "
            "(the healed file has it)",
            rig.calibration.cameras[camera].camera.id);
      }
    }
  }
  health_->Observe(tracker_->bump_detector(), t_ns, healer_ ? healer_->progress() : HealProgress{});
  int tracking = 0;
  for (int i = 0; i < tracker_->size(); ++i) {
    const TrackSummary& s = summaries_[i];
    const ObjectTracker& ot = tracker_->object(i);
    camera_ids_.clear();
    marker_ids_.clear();
    if (s.has_pose) {
      // The cameras and markers the accepted solve used (rejected outliers left out).
      ot.UsedObservations(&used_cameras_, &marker_ids_);
      for (const int c : used_cameras_) camera_ids_.push_back(rig.calibration.cameras[c].camera.id);
      last_pose_[i] = s.rig_from_object;
      ++tracking;
    }
    PoseRecord r;
    r.summary = &s;
    r.object_id = &ot.object_id();
    r.frame_set_seq = seq;
    r.exposure_ns = t_ns;
    r.arrival_ns = arrival_ns;
    r.detection_done_ns = detection_done;
    r.solve_done_ns = solved;
    r.camera_ids = &camera_ids_;
    r.marker_ids = &marker_ids_;
    r.last_pose = &last_pose_[i];
    const int64_t published = publisher_->PublishPose(r);
    if (options_.test_on_pose) options_.test_on_pose(r);
    if (published > 0 && arrived) {
      latency_.from_first_arrival.Add(published - first_arrival);
      // A set emitted at its deadline (or pushed out) waited for that, not for its last frame;
      // one complete but for cameras known gone did not wait.
      if (set.reason == capture::EmitReason::kComplete) {
        latency_.from_last_arrival.Add(published - last_arrival);
        latency_.arrival_spread.Add(last_arrival - first_arrival);
      }
    }
  }
  if (options_.trace)  // emitted ~ t0 (the set came out of the assembler just before)
    options_.trace->Add(
        critical, seq,
        {t_ns, detection_done, critical_popped, t0, solved, MonotonicNowNs(),
         static_cast<int64_t>(set.reason), static_cast<int64_t>(set.missing.size())});
  counters_.objects_tracking.store(tracking, std::memory_order_relaxed);
  counters_.sets.fetch_add(1, std::memory_order_relaxed);
  if (!set.complete()) counters_.sets_incomplete.fetch_add(1, std::memory_order_relaxed);
  counters_.last_set_ns.store(solved, std::memory_order_relaxed);
  for (auto& t : next_frame_ns_)
    if (t == 0) t = t_ns + options_.assembler.frame_period_ns;  // camera missing from this set
  Predict();
}

SkewStats TrackingStage::TakeSkew(int k) {
  TrackingCounters::SkewWindow& w = counters_.skew[k];
  SkewStats s;
  s.sets = w.sets.exchange(0, std::memory_order_relaxed);
  const int64_t sum = w.sum_ns.exchange(0, std::memory_order_relaxed);
  s.max_abs_ms = w.max_abs_ns.exchange(0, std::memory_order_relaxed) * 1e-6;
  s.mean_ms = s.sets > 0 ? sum * 1e-6 / s.sets : 0.0;
  return s;
}

void TrackingStage::RecordSkew(TrackingCounters::SkewWindow* w, int64_t skew_ns) {
  w->sum_ns.fetch_add(skew_ns, std::memory_order_relaxed);
  w->sets.fetch_add(1, std::memory_order_relaxed);
  const int64_t a = skew_ns < 0 ? -skew_ns : skew_ns;
  int64_t m = w->max_abs_ns.load(std::memory_order_relaxed);
  while (a > m && !w->max_abs_ns.compare_exchange_weak(m, a, std::memory_order_relaxed)) {
  }
}

// The first frame time on t_ns's grid (frame period) that is not before now_ns.
int64_t TrackingStage::NextFrameAfter(int64_t t_ns, int64_t now_ns) const {
  const int64_t p = options_.assembler.frame_period_ns;
  if (t_ns >= now_ns || p <= 0) return t_ns;
  return t_ns + p * ((now_ns - t_ns + p - 1) / p);
}

// Where every tracked object's markers should appear in each camera's next frame (markers
// facing the camera, inside the image), at that camera's own next frame time (free-running
// cameras are skewed): the detection threads search there.
void TrackingStage::Predict() {
  const RigSnapshot& rig = *active_rig_;
  const int64_t now = MonotonicNowNs();
  for (size_t k = 0; k < rig.calibration_index.size(); ++k) {
    const bool remote =
        options_.first_remote_camera >= 0 && static_cast<int>(k) >= options_.first_remote_camera;
    // A detection node takes its next frame after now, not the frame after this set: when the
    // sets come late (a set waited for a slow node's cameras, this thread waited for a core),
    // a prediction for set + 1 period is for a frame the node detected long ago, more than its
    // max_late_periods away from every frame it still has, so it searched full frames (99 % at
    // load 16, docs/benchmarks.md). Local cameras' frames wait for their set: set + 1 period.
    const int64_t next_t_ns = remote ? NextFrameAfter(next_frame_ns_[k], now) : next_frame_ns_[k];
    tracker_->PredictMarkerCorners(next_t_ns, rig.calibration_index[k], &quads_);
    predictions_->Write(static_cast<int>(k), quads_, next_t_ns, rig.generation);
    // A received camera's detection node searches there too (also an empty list: full frame).
    if (remote) {
      NodeStamp stamp;
      stamp.node_id = &options_.node_id;
      stamp.calibration_id = &rig.calibration_id;
      stamp.camera_id = &rig.camera(static_cast<int>(k)).id;
      stamp.realtime_minus_mono_ns = RealtimeMinusMonotonicNs();
      ToMarkerPredictions(quads_, next_t_ns, stamp, &prediction_message_);
      if (routes_)
        publisher_->PublishPredictions(
            prediction_message_,
            routes_->Route(static_cast<int>(k) - options_.first_remote_camera));
      else
        publisher_->PublishPredictions(prediction_message_);
    }
  }
}

}  // namespace mct::daemon
