#include "daemon/service.h"

#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "capture/imageio/image_io.h"
#include "daemon/camera_group.h"
#include "daemon/control_socket.h"
#include "daemon/detect_stage.h"
#include "daemon/detection_worker.h"
#include "daemon/node_clock.h"
#include "daemon/node_receiver.h"
#include "daemon/notify.h"
#include "daemon/publisher.h"
#include "daemon/recorder.h"
#include "daemon/service_impl.h"
#include "daemon/service_parts.h"
#include "daemon/signals.h"
#include "daemon/status.h"
#include "daemon/tracking_stage.h"

namespace mct::daemon {

Status Service::Impl::Build() {
  const DaemonOptions& o = options;
  auto rig = MakeRigSnapshot(o, o.calibration_path);
  if (!rig.ok()) return rig.error();
  if (o.cameras.empty()) {
    cameras = MakeNoCameras(o.fuse.fps);
  } else {
    auto group = MakeCameraGroup(o, GroupFaultsFromEnv());
    if (!group.ok()) return group.error();
    cameras = std::move(*group);
  }
  if (o.role == Role::kFuse && std::abs(cameras->fps() / o.fuse.fps - 1.0) > 1e-6)
    return MakeError("fuse.fps: " + std::to_string(o.fuse.fps) +
                     " Hz is not the local cameras' rate of " + std::to_string(cameras->fps()) +
                     " Hz (one frame period for every camera)");
  auto pub = Publisher::Create(o.lcm);
  if (!pub.ok()) return pub.error();
  publisher = std::move(*pub);
  // Cameras of the frame sets: the local ones (detection threads), then the received ones.
  const int n_local = cameras->num_cameras();
  const int n = n_local + static_cast<int>(o.fuse.cameras.size());
  // Room for a few frame sets; a stalled tracker drops the oldest detections. Spares: enough
  // for every item that can be in flight (queue, pending and emitted sets, one per thread).
  const int queue_items = o.fuse.queue_items > 0 ? o.fuse.queue_items
                          : cameras->paced()     ? 8 * n
                                                 : 64 * n;
  const int pending_sets =
      cameras->paced() ? capture::FrameSetAssemblerOptions{}.max_pending_sets : 8;
  detections = std::make_unique<BoundedQueue<CameraDetections>>(
      queue_items, queue_items + (2 * pending_sets + 3) * n,
      [](CameraDetections& d) { d.Reserve(); });
  predictions = std::make_unique<PredictionBoard>(n);

  if (auto st = BuildRoles(*rig, n); !st.ok()) return st;

  if (auto st = BuildRecorder(); !st.ok()) return st;
  // Snapshots on every role with cameras (recording only on role all: BuildRecorder).
  if (tracking) tracking->SetRecorder(recorder.get());
  if (detect) detect->SetRecorder(recorder.get());

  // `threads` caps how many cameras detect at once (each keeps its thread); >= cameras: no cap.
  gate = std::make_unique<DetectionGate>(o.threads > 0 && o.threads < n_local ? o.threads : 0);
  if (n_local > 0 && o.detector.roi_search && o.detector.background_full_frame) {
    std::vector<cv::Size> sizes;
    for (int k = 0; k < n_local; ++k) {
      const capture::SourceConfig& sc = cameras->camera(k).config();
      sizes.emplace_back(sc.width, sc.height);
    }
    // One adaptive-threshold window (13 px, the middle of OpenCV's 3/13/23) at a third of the
    // cost: bench_detection measured it finds 97 % of the markers the three find (0.651 vs
    // 0.671 of the visible ones); what it misses is searched with all three by the regions
    // once the tracker predicts it.
    MarkerDetectorOptions background = o.detector.markers;
    background.threshold_window_min = background.threshold_window_max = 13;
    auto d = Discovery::Create(background, sizes);
    if (!d.ok()) return MakeError("detector: " + d.error().message);
    discovery = std::move(*d);
  }
  const int64_t period_ns = static_cast<int64_t>(1e9 / cameras->fps());
  for (int k = 0; k < n_local; ++k) {
    DetectionWorkerOptions wo;
    wo.camera = k;
    wo.markers = o.detector.markers;
    wo.markers.edge_lines.response_gamma = CameraResponseGamma(o, k);
    wo.response_gamma = o.cameras[k].response_gamma;
    wo.tracking = o.detector.tracking;
    wo.roi_search = o.detector.roi_search;
    wo.frame_period_ns = period_ns;
    // Spread the cameras' periodic full frames over the period instead of one frame set.
    wo.tracking.full_frame_phase = o.detector.tracking.full_frame_every_n * k / n_local;
    wo.cpu = o.cameras[k].cpu;
    wo.rt_priority = o.cameras[k].rt_priority;
    // role detect: a frame the fusion node's sets will have given up on is not detected.
    if (o.role == Role::kDetect && cameras->paced()) wo.max_frame_age_ns = o.frame_sets.deadline_ns;
    wo.snapshot_version = [this] {
      return tracking ? tracking->rig_version() : detect->rig_version();
    };
    auto w = DetectionWorker::Create(
        wo, &cameras->camera(k), detections.get(), predictions.get(), discovery.get(),
        [this] { return Snapshot(); }, gate.get(), recorder.get());
    if (!w.ok()) return MakeError("detector: " + w.error().message);
    workers.push_back(std::move(*w));
  }
  camera_retry_ns.assign(n_local, 0);
  auto clk = NodeClockReporter::Create(o);
  if (!clk.ok()) return clk.error();
  clock = std::move(*clk);
  if (receiver && clock)  // the peers' PTP reports are compared with this host's own
    receiver->SetOwnClockOffset([c = clock.get()] { return c->OwnOffsetNs(MonotonicNowNs()); });
  follow_ns = static_cast<int64_t>(o.follow_calibration_s * 1e9);
  camera_rearming.assign(n_local, 0);
  status = std::make_unique<StatusReporter>(&o, cameras.get(), tracking.get(), &workers,
                                            detections.get(), publisher.get(), detect.get(),
                                            receiver.get());
  if (auto st = cameras->Configure(); !st.ok()) return st;
  return OpenControl();
}

// $STATE_DIRECTORY/sessions (systemd: colon-separated, ours first), or "" without one.
std::string SessionsDir() {
  const char* state = std::getenv("STATE_DIRECTORY");
  if (!state || !*state) return "";
  const std::string dir(state);
  return dir.substr(0, dir.find(':')) + "/sessions";
}

Status Service::Impl::BuildRecorder() {
  const DaemonOptions& o = options;
  RecorderOptions ro;
  ro.sessions_dir = SessionsDir();
  // Image sizes for the coverage grid: the calibrated ones (the cameras are not configured yet;
  // a free-running camera's size must equal its calibration's, daemon_config.h).
  for (int k = 0; k < cameras->num_cameras(); ++k) {
    ro.camera_ids.push_back(o.cameras[k].id);
    const Camera& cam = o.calibration.cameras[o.calibration.CameraIndex(o.cameras[k].id)].camera;
    ro.image_sizes.emplace_back(cam.width, cam.height);
  }
  auto header =
      capture::SessionHeaderFor(o.calibration, ro.camera_ids, o.detector.markers.dictionary);
  // Each recording's header states the response each camera's live corners are made with: the
  // config's, else the running calibration's (as the detection workers follow it on a reload),
  // so that `recalibrate` of the session writes it (docs/formats.md).
  ro.response_gamma = [this, n = ro.camera_ids.size()] {
    const std::shared_ptr<const RigSnapshot> rig = Snapshot();
    std::vector<double> g;
    bool linear = true;
    for (size_t k = 0; k < n; ++k) {
      const double rg = rig->calibration.cameras[rig->calibration_index[k]].response_gamma;
      g.push_back(options.cameras[k].response_gamma.value_or(rg));
      linear = linear && g.back() == 1.0;
    }
    return linear ? std::vector<double>{} : g;
  };
  // A calibration without markers cannot be recorded for; tracking is not affected. A detection
  // or fusion node holds only part of the rig's frame sets (docs/scale-out.md): record with the
  // standalone tool there, or on a `role: all` service.
  if (o.role != Role::kAll)
    ro.unavailable = std::string("this mctrackd runs role ") + RoleName(o.role) +
                     ": recording through the service needs role all";
  else if (header.ok())
    ro.header = {std::move(*header), o.config_path, o.calibration_path};
  else
    ro.unavailable = header.error().message;
  CameraGroup* group = cameras.get();
  recorder = std::make_unique<Recorder>(std::move(ro), [group](int k) -> std::string {
    const capture::CameraSource& s = group->camera(k);
    return s.state() == capture::SourceState::kError ? s.error_message() : std::string();
  });
  return OkStatus();
}

// control.socket, or $RUNTIME_DIRECTORY/control.sock; none without either. A configured socket
// that cannot be opened fails the start; the default one is only warned about (a host without
// the `mctrack` group still tracks).
Status Service::Impl::OpenControl() {
  ControlSocketOptions co;
  co.path = ServiceControlSocket(options.control);
  co.group = options.control.group;
  if (co.path.empty()) {
    spdlog::info("no control socket (no control.socket and no $RUNTIME_DIRECTORY)");
    return OkStatus();
  }
  Recorder* r = recorder.get();
  auto s = ControlSocket::Open(co, [r](const std::string& req, const PeerCredentials& peer,
                                       ControlConnection& c) { r->Handle(req, peer, c); });
  if (!s.ok()) {
    if (!options.control.socket.empty()) return MakeError("control.socket: " + s.error().message);
    spdlog::warn("no control socket: {}", s.error().message);
    return OkStatus();
  }
  control = std::move(*s);
  spdlog::info("control socket {} (group {})", co.path, co.group);
  // Recordings and snapshots write PNGs through the plugin, loaded only when one is asked for.
  if (auto p = imageio::ImageIoPluginPresent(); !p.ok())
    spdlog::warn("mctrack record and snapshot will fail: {}", p.error().message);
  return OkStatus();
}

FrameTrace* Service::Impl::AddTrace(const std::string& kind, std::vector<std::string> stamps,
                                    const RigSnapshot& rig, int n, size_t capacity) {
  const std::string dir = FrameTrace::DirFromEnv();
  if (dir.empty()) return nullptr;
  std::vector<std::string> ids;
  for (int k = 0; k < n; ++k) ids.push_back(rig.camera(k).id);
  traces.emplace_back(dir + "/" + options.node_id + "." + kind + ".csv",
                      std::make_unique<FrameTrace>(kind, std::move(stamps), ids, capacity));
  spdlog::warn("MCTRACKD_TEST_TRACE: {} rows traced into {} at the stop (test hook)", kind,
               traces.back().first);
  return traces.back().second.get();
}

// The stage after detection: the tracker (role all, fuse) or the sender (detect); and for
// fuse the receiver of the detection nodes' detections.
Status Service::Impl::BuildRoles(const std::shared_ptr<const RigSnapshot>& rig, int n) {
  const DaemonOptions& o = options;
  constexpr size_t kTraceRows = 400'000;  // MCTRACKD_TEST_TRACE: 32 cameras at 60 Hz for 200 s
  if (o.role == Role::kDetect) {
    DetectStageOptions ds;
    ds.trace = AddTrace("sent",
                        {"trigger_ns", "arrival_ns", "frame_popped_ns", "detect_start_ns",
                         "detect_done_ns", "sender_popped_ns", "sent_ns"},
                        *rig, n, kTraceRows);
    ds.node_id = o.node_id;
    ds.test_clock_offset_ns = ClockOffsetNsFromEnv();
    if (ds.test_clock_offset_ns != 0)
      spdlog::warn("MCTRACKD_TEST_CLOCK_OFFSET_MS: realtime stamps sent {} ms off (test hook)",
                   ds.test_clock_offset_ns * 1e-6);
    ds.url = o.lcm.NodePredictionsUrl(o.node_id);  // one of its own with predictions_per_node
    if (o.lcm.predictions_per_node)
      spdlog::info("predictions for this node on {} (lcm.predictions_per_node)", ds.url);
    ds.predictions_prefix = o.lcm.predictions_channel_prefix;
    ds.node_status_channel = o.lcm.node_status_channel;
    ds.status_url = o.lcm.url;
    ds.rt_priority = o.node_rt_priority;
    for (const DaemonCameraOptions& c : o.cameras) ds.camera_ids.push_back(c.id);
    auto d = DetectStage::Create(ds, rig, detections.get(), publisher.get(), predictions.get());
    if (!d.ok()) return d.error();
    detect = std::move(*d);
    return OkStatus();
  }
  TrackingStageOptions ts;
  ts.assembler = o.frame_sets;
  ts.assembler.num_cameras = n;
  ts.assembler.frame_period_ns = static_cast<int64_t>(1e9 / cameras->fps());
  ts.assembler.grouping = cameras->free_running() ? capture::FrameSetGrouping::kNearest
                                                  : capture::FrameSetGrouping::kTrigger;
  if (!cameras->paced()) {  // offline replay: nothing is late, a set waits for every camera
    ts.assembler.deadline_ns = 10'000'000'000;
    ts.assembler.max_pending_sets = 256;
  }
  ts.tracker = o.tracker;
  ts.rt_priority = o.tracker_rt_priority;
  ts.calibration_path = o.calibration_path;
  ts.publish_detections = o.lcm.publish_detections;
  if (o.role == Role::kFuse) {
    ts.first_remote_camera = n - static_cast<int>(o.fuse.cameras.size());
    ts.node_id = o.node_id;
  }
  ts.trace = AddTrace("set",
                      {"trigger_ns", "last_received_ns", "last_popped_ns", "emitted_ns",
                       "solved_ns", "published_ns", "reason", "missing"},
                      *rig, n, kTraceRows / 8);
  ts.test_hang_after_ns = HangAfterNsFromEnv();
  StallFromEnv(&ts);
  auto stage = TrackingStage::Create(ts, rig, detections.get(), publisher.get(), predictions.get());
  if (!stage.ok()) return MakeError("calibration: " + stage.error().message);
  tracking = std::move(*stage);
  if (o.role != Role::kFuse) return OkStatus();
  NodeReceiverOptions ro;
  ro.url = o.lcm.NodeDetectionsUrl();
  ro.channel_prefix = o.lcm.node_detections_channel_prefix;
  ro.cameras = o.fuse.cameras;
  ro.first_camera = n - static_cast<int>(o.fuse.cameras.size());
  ro.node_timeout_ns = static_cast<int64_t>(o.fuse.node_timeout_ms * 1e6);
  ro.clock_limit_ns = ts.assembler.tolerance_ns();
  ro.test_loss_pct = ReceiveLossPctFromEnv();
  ro.clock_channel = o.lcm.node_clock_channel;
  ro.node_id = o.node_id;
  ro.rt_priority = o.node_rt_priority;
  ro.trace =
      AddTrace("received",
               {"trigger_ns", "node_detect_done_ns", "lcm_received_ns", "handled_ns", "pushed_ns"},
               *rig, n, kTraceRows);
  if (ro.test_loss_pct > 0.0)
    spdlog::warn("MCTRACKD_TEST_RECEIVE_LOSS_PCT: {} % of the node messages dropped (test hook)",
                 ro.test_loss_pct);
  TrackingStage* st = tracking.get();
  auto r = NodeReceiver::Create(ro, detections.get(), [st] { return st->snapshot(); });
  if (!r.ok()) return r.error();
  receiver = std::move(*r);
  // The receiver knows which node sends which camera: their predictions go to its URL.
  if (o.lcm.predictions_per_node) tracking->SetCameraNodes(receiver.get());
  return OkStatus();
}

Service::Service(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Service::~Service() = default;

Result<std::unique_ptr<Service>> Service::Create(const DaemonOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  if (auto st = impl->Build(); !st.ok()) return st.error();
  return std::unique_ptr<Service>(new Service(std::move(impl)));
}

bool Service::reload_abandoned() const { return impl_->reload != nullptr; }
bool Service::cameras_abandoned() const { return impl_->cameras_abandoned; }

int Service::Run(const ServiceRunOptions& run) {
  Impl& m = *impl_;
  assert(run.signals != nullptr);
  if (m.tracking) m.tracking->Start();
  if (m.detect) m.detect->Start();
  if (m.receiver) m.receiver->Start();
  if (m.clock) m.clock->Start();
  if (m.discovery) m.discovery->Start();
  for (auto& w : m.workers) w->Start();
  if (auto st = m.cameras->Start(); !st.ok()) {
    spdlog::error("cameras: {}", st.error().message);
    m.Shutdown();
    return 1;
  }
  TestStartPause("streaming");
  run.signals->EndStartUp();
  const int64_t start = MonotonicNowNs();
  spdlog::info(
      "role {}, node {}: streaming {} cameras at {:.1f} fps{}, {} {} objects, calibration {}",
      RoleName(m.options.role), m.options.node_id, m.cameras->num_cameras(), m.cameras->fps(),
      m.receiver ? fmt::format(", receiving {} from detection nodes", m.receiver->num_cameras())
                 : std::string(),
      m.tracking ? "tracking" : "detecting the markers of", m.options.objects.size(),
      m.Snapshot()->calibration_id);
  bool ready = false;
  int64_t last_watchdog = 0, last_status = start;
  const int64_t wd_period = m.notifier.watchdog_period_ns() / 2;
  while (true) {
    const int sig = run.signals->Wait(20'000'000);
    if (sig == SIGTERM || sig == SIGINT) {
      spdlog::info("{}: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      break;
    }
    if (sig == SIGHUP) m.Reload();
    if (m.reload && m.reload->done.load(std::memory_order_acquire)) m.FinishReload();
    const int64_t now = MonotonicNowNs();
    if (std::string why;
        m.detect && !m.reload && m.detect->FollowCalibration(now, m.follow_ns, &why))
      m.Reload(why);  // the fusion node has another calibration: this node's file may be newer
    if (run.run_for_s > 0 && now - start >= static_cast<int64_t>(run.run_for_s * 1e9)) {
      spdlog::info("run time of {} s elapsed: stopping", run.run_for_s);
      break;
    }
    if (m.cameras->finished() && m.detections->size() == 0 &&
        now - m.LastOutputNs() > 200'000'000) {
      spdlog::info("replay finished: stopping");
      break;
    }
    if (!ready && m.status->AllStreaming() && m.LastOutputNs() > 0) {
      ready = true;
      m.notifier.Ready();
      spdlog::info(m.tracking ? "ready: every camera streams and frame sets are tracked"
                              : "ready: every camera streams and detections are sent");
    } else if (!ready && m.status->AllStreaming() && m.status->AllWaiting(now)) {
      ready = true;  // an idle cell at start-up: the service is up, the first pulse starts it
      m.notifier.Ready();
      spdlog::info("ready: every camera streams and waits for its hardware trigger");
    }
    if (wd_period > 0 && now - last_watchdog >= wd_period && m.PingWatchdog(now))
      last_watchdog = now;
    m.RearmCameras(now);
    m.ReturnFreedMemory(now);
    m.status->Supervise(now);  // detection nodes gone / back / refused: logged at once
    if (now - last_status >= 1'000'000'000) {
      const std::string text = m.status->Publish(now - last_status);
      m.notifier.Status(text);
      spdlog::debug("status: {}", text);
      if (m.clock) m.clock->Publish(now, m.receiver ? m.receiver->clocks() : nullptr);
      last_status = now;
    }
  }
  m.notifier.Stopping();
  if (m.reload)
    spdlog::warn("the reload of {} is still reading the file: abandoned",
                 m.options.calibration_path);
  m.Shutdown();
  StopSummaryParts parts;
  parts.run_s = (MonotonicNowNs() - start) * 1e-9;
  parts.cameras = m.cameras.get();
  parts.workers = &m.workers;
  parts.discovery = m.discovery.get();
  parts.tracking = m.tracking.get();
  parts.detect = m.detect.get();
  parts.receiver = m.receiver.get();
  parts.gate = m.gate.get();
  parts.detections = m.detections.get();
  parts.publisher = m.publisher.get();
  parts.late = m.status->LateFrames();
  LogStopSummary(parts);
  for (const auto& [path, trace] : m.traces) {
    std::string why;
    if (!trace->Write(path, &why))
      spdlog::error("MCTRACKD_TEST_TRACE: {}", why);
    else if (trace->dropped() > 0)
      spdlog::warn("MCTRACKD_TEST_TRACE: {}: {} rows beyond its capacity not kept", path,
                   trace->dropped());
  }
  return 0;
}

}  // namespace mct::daemon
