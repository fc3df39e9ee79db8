#include "daemon/service_parts.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>

#include <spdlog/spdlog.h>

#include "capture/source/camera_source.h"
#include "config/calibration_io.h"
#include "config/lcm_config.h"
#include "core/base/content_id.h"
#include "core/base/input_file.h"
#include "daemon/service.h"

namespace mct::daemon {

void ReloadDelayFromEnv() {
  if (const char* v = std::getenv("MCTRACKD_TEST_RELOAD_DELAY_S"))
    std::this_thread::sleep_for(std::chrono::duration<double>(std::atof(v)));
}

int64_t HangAfterNsFromEnv() {
  const char* v = std::getenv("MCTRACKD_TEST_HANG_AFTER_S");
  return v ? static_cast<int64_t>(std::atof(v) * 1e9) : 0;
}

void StallFromEnv(TrackingStageOptions* ts) {
  const char* v = std::getenv("MCTRACKD_TEST_STALL");
  double after_s = 0.0, ms = 0.0;
  if (v && std::sscanf(v, "%lf:%lf", &after_s, &ms) == 2 && after_s >= 0.0 && ms > 0.0) {
    ts->test_stall_after_ns = static_cast<int64_t>(after_s * 1e9);
    ts->test_stall_ns = static_cast<int64_t>(ms * 1e6);
  }
}

int64_t ClockOffsetNsFromEnv() {
  const char* v = std::getenv("MCTRACKD_TEST_CLOCK_OFFSET_MS");
  return v ? static_cast<int64_t>(std::atof(v) * 1e6) : 0;
}

double ReceiveLossPctFromEnv() {
  const char* v = std::getenv("MCTRACKD_TEST_RECEIVE_LOSS_PCT");
  const double p = v ? std::atof(v) : 0.0;
  return p > 0.0 && p <= 100.0 ? p : 0.0;
}

namespace {

class NoCameras : public CameraGroup {
 public:
  explicit NoCameras(double fps) : fps_(fps) {}
  ~NoCameras() override { JoinRestarts(); }  // the rule of camera_group.h (never re-armed)
  int num_cameras() const override { return 0; }
  capture::CameraSource& camera(int) override { std::abort(); }  // there is none to ask for
  Status Configure() override { return OkStatus(); }
  Status Start() override { return OkStatus(); }
  Status Stop() override { return OkStatus(); }
  double fps() const override { return fps_; }

 private:
  double fps_;
};

}  // namespace

std::unique_ptr<CameraGroup> MakeNoCameras(double fps) { return std::make_unique<NoCameras>(fps); }

uint64_t RegionsFromGeneration(const RigSnapshot& previous, const RigSnapshot& next) {
  if (previous.calibration_index.size() != next.calibration_index.size()) return 0;
  for (const RigidObject& o : next.calibration.objects)
    for (const MarkerPlacement& m : o.markers)
      if (!(previous.MarkerSize(m.id) > 0.0)) return 0;
  return previous.generation;
}

Result<std::shared_ptr<const RigSnapshot>> MakeRigSnapshot(const DaemonOptions& o,
                                                           const std::string& file,
                                                           const RigSnapshot* previous) {
  auto bytes = ReadInputFile(file, kMaxConfigFileBytes);
  if (!bytes.ok()) return bytes.error();
  auto parsed = ParseCalibration(file, *bytes);
  if (!parsed.ok()) return parsed.error();
  const Calibration& calibration = *parsed;
  auto rig = std::make_shared<RigSnapshot>();
  rig->calibration.reference_camera = calibration.reference_camera;
  rig->calibration.cameras = calibration.cameras;
  // Daemon camera order: the local cameras, then those received from detection nodes.
  std::vector<std::string> ids;
  for (const DaemonCameraOptions& cam : o.cameras) ids.push_back(cam.id);
  ids.insert(ids.end(), o.fuse.cameras.begin(), o.fuse.cameras.end());
  for (const std::string& id : ids) {
    const int idx = calibration.CameraIndex(id);
    if (idx < 0) return MakeError(file + ": camera '" + id + "' is not in the calibration");
    rig->calibration_index.push_back(idx);
  }
  std::vector<std::string> objects = o.objects;
  if (o.objects_from_calibration) {  // every object of this file, not only the first file's
    objects.clear();
    for (const RigidObject& ob : calibration.objects) objects.push_back(ob.id);
    if (objects.empty()) return MakeError(file + ": no objects to track");
  }
  std::map<int, std::string> owner;  // as the config check at start: each marker on one object
  for (const std::string& id : objects) {
    auto it = std::find_if(calibration.objects.begin(), calibration.objects.end(),
                           [&](const RigidObject& ob) { return ob.id == id; });
    if (it == calibration.objects.end())
      return MakeError(file + ": object '" + id + "' is not in the calibration");
    if (o.lcm.pose_channel_prefix.size() + id.size() > kMaxLcmChannel)
      return MakeError(file + ": the pose channel of object '" + id + "' would be longer than " +
                       std::to_string(kMaxLcmChannel) + " chars");
    for (const MarkerPlacement& m : it->markers)
      if (auto [other, fresh] = owner.emplace(m.id, id); !fresh)
        return MakeError(file + ": marker " + std::to_string(m.id) + " is on both objects '" +
                         other->second + "' and '" + id + "'");
    rig->calibration.objects.push_back(*it);
  }
  rig->calibration_id = ContentId(*bytes);
  static std::atomic<uint64_t> generations{0};
  rig->generation = ++generations;
  if (previous) rig->regions_from_generation = RegionsFromGeneration(*previous, *rig);
  return std::shared_ptr<const RigSnapshot>(std::move(rig));
}

namespace {

// The stop summary's latency line (tests/lcm/latency_stats.py parses it). The set's last
// arrival -> publish is the pipeline's own share; the spread is the cameras' (e.g. fake GigE
// cameras that deliver a triggered frame 5-20 ms apart on 2 cores).
void LogSetLatency(const SetLatency& l) {
  auto ms = [](const LatencyHistogram& h, double q) { return h.QuantileNs(q) * 1e-6; };
  spdlog::info(
      "latency over {} poses: first frame arrival -> publish p50 {:.2f} / p99 {:.2f} / max "
      "{:.2f} ms; in the {} complete sets, last frame arrival -> publish p50 {:.2f} / p99 {:.2f} / "
      "max {:.2f} ms; "
      "arrival spread p50 {:.2f} / p99 {:.2f} ms",
      l.from_first_arrival.count(), ms(l.from_first_arrival, 0.5), ms(l.from_first_arrival, 0.99),
      l.from_first_arrival.max_ns() * 1e-6, l.from_last_arrival.count(),
      ms(l.from_last_arrival, 0.5), ms(l.from_last_arrival, 0.99),
      l.from_last_arrival.max_ns() * 1e-6, ms(l.arrival_spread, 0.5), ms(l.arrival_spread, 0.99));
}

}  // namespace

void LogStopSummary(const StopSummaryParts& p) {
  if (p.receiver)
    for (const std::string& line : p.receiver->StopSummary(p.late)) spdlog::info("{}", line);
  if (p.tracking) {
    const auto& c = p.tracking->counters();
    spdlog::info(
        "stopped after {:.1f} s: {} frame sets ({} incomplete, {} late frames), {} pose "
        "messages not sent; at most {} detections ran at once (threads: {})",
        p.run_s, c.sets.load(), c.sets_incomplete.load(), p.tracking->late_items(),
        p.publisher->failures(), p.gate->max_active(),
        p.gate->slots() > 0 ? std::to_string(p.gate->slots()) : std::string("no cap"));
    LogSetLatency(p.tracking->latency());
  } else {
    spdlog::info(
        "stopped after {:.1f} s: {} detection messages sent, {} refused by LCM; {} prediction "
        "messages used, {} refused (another calibration, malformed)",
        p.run_s, p.detect->sent(), p.detect->send_failures(), p.detect->predictions_used(),
        p.detect->predictions_refused());
  }
  const auto& workers = *p.workers;
  for (int k = 0; k < p.cameras->num_cameras(); ++k) {
    const capture::SourceCounters sc = p.cameras->camera(k).counters();
    if (sc.frames_skipped > 0)
      spdlog::warn("{}: {} recorded frames skipped (unusable images, named above)",
                   p.cameras->camera(k).config().camera_id, sc.frames_skipped);
    spdlog::info(
        "{}: {} frames, {} dropped (queue full {}, no buffer {}, trigger overrun {}, lost by "
        "the camera link {}), "
        "missing from {} sets; {} of {} detections searched the full frame; {} background "
        "full frames ({} skipped: previous one busy), {} markers found by them; {} frames "
        "searched with a late prediction, {} in full (the prediction more than 6 periods away); "
        "{} tracked markers refined in place, {} found in regions{}",
        p.cameras->camera(k).config().camera_id, sc.frames_captured,
        sc.pool.dropped_oldest + sc.pool.no_free_buffer + sc.trigger_overruns + sc.frames_lost,
        sc.pool.dropped_oldest, sc.pool.no_free_buffer, sc.trigger_overruns, sc.frames_lost,
        p.tracking ? p.tracking->counters().missing[k].load() : 0, workers[k]->full_frames(),
        workers[k]->frames(), workers[k]->background_requests(),
        p.discovery ? p.discovery->dropped(k) : 0, workers[k]->discovered(),
        workers[k]->late_predictions(), workers[k]->old_predictions(), workers[k]->refined(),
        workers[k]->region_found(),
        workers[k]->stale_frames() == 0
            ? std::string()
            : fmt::format("; {} frames dropped as older than frame_sets.deadline_ms",
                          workers[k]->stale_frames()));
  }
  // Recycling (docs/daemon.md, "heap use per frame"): non-zero only under overload.
  const auto& spares = p.detections->spares();
  spdlog::info(
      "storage recycling: {} detections filled without a spare (pool empty), {} freed (pool "
      "full); {} frame sets made without a spare",
      spares.misses(), spares.overflows(), p.tracking ? p.tracking->sets_allocated() : 0);
}

}  // namespace mct::daemon
