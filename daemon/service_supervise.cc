// The supervisor's work between two waits of Service::Run (a reload, the watchdog's health, the
// cameras' re-arm, returning freed memory) and the stop sequence (daemon/service_impl.h).
#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/base/clock.h"
#include "daemon/service_impl.h"
#include "daemon/service_parts.h"

namespace mct::daemon {

namespace {

std::shared_ptr<ReloadJob> StartReload(const DaemonOptions& options,
                                       std::shared_ptr<const RigSnapshot> previous) {
  auto job = std::make_shared<ReloadJob>();
  job->options = options;
  job->previous = std::move(previous);  // reloads run one at a time: still the one in use after
  std::thread([job] {
    ReloadDelayFromEnv();
    job->result = MakeRigSnapshot(job->options, job->options.calibration_path, job->previous.get());
    job->done.store(true, std::memory_order_release);
  }).detach();
  return job;
}

}  // namespace

void Service::Impl::Reload(const std::string& why) {
  if (reload) {  // the file is re-read once the running read ends: it may have changed since
    spdlog::info("{}: the previous reload is still reading {}; another follows it", why,
                 options.calibration_path);
    reload_again = true;
    return;
  }
  notifier.Reloading();
  spdlog::info("{}: reloading the calibration {}", why, options.calibration_path);
  reload = StartReload(options, Snapshot());
}

// The supervisor's half of a reload, once its thread is done: swap the tracker's calibration.
void Service::Impl::FinishReload() {
  const std::shared_ptr<ReloadJob> job = std::move(reload);
  const auto& snap = *job->result;
  Status st = snap.ok() ? OkStatus() : Status(snap.error());
  std::shared_ptr<const RigSnapshot> rig = snap.ok() ? *snap : nullptr;
  if (st.ok() && tracking) st = tracking->Replace(rig);
  if (st.ok() && detect) detect->Replace(rig);
  if (st.ok())
    spdlog::info("calibration {} in use from the next frame set", rig->calibration_id);
  else
    spdlog::error("reload rejected, calibration {} keeps running: {}", Snapshot()->calibration_id,
                  st.error().message);
  notifier.Ready();
  ScheduleTrim(MonotonicNowNs());
  if (reload_again) {
    reload_again = false;
    Reload();
  }
}

bool Service::Impl::Healthy(int64_t now, std::string* why) const {
  const int64_t stall = static_cast<int64_t>(options.watchdog_stall_ms * 1e6);
  auto stuck = [&](const char* what, int64_t beat) {
    if (why) *why = fmt::format("{} without progress for {:.0f} ms", what, (now - beat) * 1e-6);
    return false;
  };
  const int64_t beat = tracking ? tracking->counters().heartbeat_ns.load() : detect->heartbeat_ns();
  if (now - beat > stall) return stuck(tracking ? "the tracker" : "the sender", beat);
  if (receiver && now - receiver->heartbeat_ns() > stall)
    return stuck("the receiver", receiver->heartbeat_ns());
  for (const auto& w : workers)
    if (now - w->heartbeat_ns() > stall) return stuck("a detection thread", w->heartbeat_ns());
  // A fusion node with no camera of its own waits for its detection nodes: while none is heard
  // no set can be made, and a restart would not help (the status says which are gone).
  if (receiver && cameras->num_cameras() == 0) {
    bool any = false;
    for (int r = 0; r < receiver->num_cameras() && !any; ++r) any = receiver->camera(r, now).alive;
    if (!any) return true;
  }
  // Hardware-triggered cameras waiting for a trigger that answer on their control channel: no
  // trigger, no frame set, and a restart would not help (the status says they wait).
  if (status->AllWaiting(now)) return true;
  // Frame sets (detections sent) must flow; the first gets a grace period.
  const int64_t last = LastOutputNs();
  if (last == 0 || now - last <= std::max<int64_t>(stall, 4e9 / cameras->fps())) return true;
  return stuck(tracking ? "frame sets" : "detections", last);
}

// Why WATCHDOG=1 is withheld, once when it starts and once when it ends: the journal then says
// which stage made systemd's watchdog fire, or how long a short stall (a loaded machine) lasted.
bool Service::Impl::PingWatchdog(int64_t now) {
  std::string why;
  if (!Healthy(now, &why)) {
    if (withheld_ns == 0) {
      spdlog::warn("watchdog withheld: {}", why);
      withheld_ns = now;
    }
    return false;
  }
  if (withheld_ns != 0)
    spdlog::warn("watchdog resumed after {:.0f} ms withheld", (now - withheld_ns) * 1e-6);
  withheld_ns = 0;
  notifier.Watchdog();
  return true;
}

void Service::Impl::RearmCameras(int64_t now) {
  for (int k = 0; k < cameras->num_cameras(); ++k) {
    capture::CameraSource& s = cameras->camera(k);
    for (const std::string& notice : s.TakeNotices()) spdlog::warn("{}", notice);  // e.g. skipped
    if (cameras->restarting(k)) {  // its re-arm runs (the status shows it in error)
      camera_rearming[k] = 1;
      continue;
    }
    if (camera_rearming[k]) ScheduleTrim(now);  // a re-arm ended: its old threads are gone
    camera_rearming[k] = 0;
    // `configured` here is a camera whose last re-arm failed (e.g. a V4L2 node still unplugged):
    // it is retried like one in error.
    if (s.state() != capture::SourceState::kError &&
        s.state() != capture::SourceState::kConfigured) {
      camera_retry_ns[k] = 0;
      continue;
    }
    // Re-arm 2 s after the error was seen, then every 2 s: a flapping camera does not spin,
    // and the status shows the error for a while.
    if (camera_retry_ns[k] == 0) camera_retry_ns[k] = now;
    if (now - camera_retry_ns[k] < 2'000'000'000) continue;
    camera_retry_ns[k] = now;
    spdlog::warn("{}: {}; re-arming", s.config().camera_id, s.error_message());
    // In the background: a gone camera's calls block for seconds (docs/cameras.md).
    cameras->RestartCameraInBackground(k, [id = s.config().camera_id](const Status& st) {
      if (!st.ok()) spdlog::error("{}: re-arm failed: {}", id, st.error().message);
    });
  }
}

// A reload's thread and a re-armed camera's new threads get whichever glibc malloc arena is
// free, and the threads they replace leave their freed memory in theirs: without this RSS grew
// by steps of 0.2-0.6 MB at such events until every arena had held every working set
// (bench/soak.sh: +3 MB in an hour, docs/benchmarks.md). malloc_trim returns the free pages of
// every arena. Run 1 s after the event, once the old calibration snapshot and the stopped
// threads' buffers are freed; never per frame. A cap on the number of arenas would also stop
// the growth but made detection threads share arenas: p99 latency 52 ms instead of 3 ms in
// bench/pipeline.sh.
void Service::Impl::ScheduleTrim(int64_t now) { trim_at_ns = now + 1'000'000'000; }

void Service::Impl::ReturnFreedMemory(int64_t now) {
  if (trim_at_ns == 0 || now < trim_at_ns) return;
  trim_at_ns = 0;
  malloc_trim(0);
  // It runs on the supervisor thread, between two watchdog pings: say when it took long.
  const double ms = (MonotonicNowNs() - now) * 1e-6;
  if (ms > 100.0)
    spdlog::warn("returning freed memory (malloc_trim) took {:.0f} ms", ms);
  else
    spdlog::debug("returning freed memory (malloc_trim) took {:.1f} ms", ms);
}

// The re-arms' join and the cameras' Stop, bounded: a gone camera's driver calls block for
// seconds (Aravis: 2.5 s per unanswered GVCP request; a re-arm's close and open took 3-7 s after
// SIGTERM), and systemd kills the service after TimeoutStopSec=5. They run on a thread of their
// own; if it has not ended after kCameraStopNs it is abandoned with the camera group: the group
// is never destroyed (~Impl), and main ends the process with std::_Exit, so no static
// destructor runs under the blocked call and no thread returns into freed memory.
void Service::Impl::StopCameras() {
  constexpr int64_t kCameraStopNs = 1'000'000'000;
  auto job = std::make_shared<CameraStopJob>();
  CameraGroup* group = cameras.get();
  std::thread([job, group] {
    group->JoinRestarts();
    (void)group->Stop();
    job->done.store(true, std::memory_order_release);
  }).detach();
  const int64_t until = MonotonicNowNs() + kCameraStopNs;
  while (!job->done.load(std::memory_order_acquire) && MonotonicNowNs() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  if (job->done.load(std::memory_order_acquire)) return;
  cameras_abandoned = true;
  std::string which;
  for (int k = 0; k < cameras->num_cameras(); ++k)
    if (cameras->restarting(k))
      which += (which.empty() ? "" : ", ") + cameras->camera(k).config().camera_id;
  const std::string text = fmt::format(
      "stopping: the cameras' stop ({}) still blocks in the camera driver after {:.1f} s; "
      "abandoned, the process ends without it",
      which.empty() ? "Stop" : "re-arm of " + which, kCameraStopNs * 1e-9);
  spdlog::warn("{}", text);
  notifier.Status(text);
}

void Service::Impl::Shutdown() {
  // The control socket first: a running recording stops ("mctrackd is stopping") and hands
  // over what it has while the pipeline still runs.
  control.reset();
  // Cameras first (their pools stop, detection threads drain), then detection, then tracker;
  // a camera re-arm still running finishes first (it would start the camera again), within a
  // bound (StopCameras).
  StopCameras();
  for (auto& w : workers) w->Stop();
  if (discovery) discovery->Stop();
  if (receiver) receiver->Stop();
  if (clock) clock->Stop();
  detections->Stop();
  if (tracking) tracking->Stop();
  if (detect) detect->Stop();
}

}  // namespace mct::daemon
