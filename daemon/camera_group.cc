#include "daemon/camera_group.h"

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

#include "capture/aravis/aravis_source.h"
#include "capture/sim/scene.h"
#include "capture/source/replay_source.h"
#include "capture/source/sim_source.h"
#include "capture/v4l2/v4l2_source.h"
#ifdef MCT_HAVE_LIBCAMERA
#include "capture/libcamera/libcamera_source.h"
#endif

namespace mct::daemon {
namespace {

capture::FramePoolOptions PoolFor(const DaemonCameraOptions& cam) {
  capture::FramePoolOptions pool;
  pool.num_buffers = cam.pool_frames;
  // Two frames may wait for the detector; a third arriving drops the oldest (live policy).
  pool.queue_capacity = std::min(2, cam.pool_frames - 1);
  pool.policy = capture::DropPolicy::kDropOldest;
  return pool;
}

class SimGroup final : public CameraGroup {
 public:
  explicit SimGroup(std::unique_ptr<capture::SimRig> rig) : rig_(std::move(rig)) {}
  ~SimGroup() override { JoinRestarts(); }  // before rig_ goes (camera_group.h)
  int num_cameras() const override { return rig_->num_cameras(); }
  capture::CameraSource& camera(int k) override { return rig_->camera(k); }
  Status Configure() override { return rig_->Configure(); }
  Status Start() override { return rig_->Start(); }
  Status Stop() override { return rig_->Stop(); }
  double fps() const override { return rig_->fps(); }
  bool free_running() const override {
    return rig_->options().trigger == capture::SimTrigger::kFreerun;
  }

 private:
  std::unique_ptr<capture::SimRig> rig_;
};

class ReplayGroup final : public CameraGroup {
 public:
  ReplayGroup(std::unique_ptr<capture::ReplaySession> session, std::vector<int> positions,
              double fps, bool realtime)
      : session_(std::move(session)),
        positions_(std::move(positions)),
        fps_(fps),
        realtime_(realtime) {}
  ~ReplayGroup() override { JoinRestarts(); }  // before session_ goes (camera_group.h)
  int num_cameras() const override { return static_cast<int>(positions_.size()); }
  capture::CameraSource& camera(int k) override { return session_->camera(positions_[k]); }
  Status Configure() override { return session_->Configure(); }
  Status Start() override { return session_->Start(); }
  Status Stop() override { return session_->Stop(); }
  double fps() const override { return fps_; }
  bool finished() const override { return session_->finished(); }
  bool paced() const override { return realtime_; }

 private:
  std::unique_ptr<capture::ReplaySession> session_;
  std::vector<int> positions_;  // config camera k -> session camera
  double fps_;
  bool realtime_;
};

Result<std::unique_ptr<CameraGroup>> MakeSim(const DaemonOptions& o, const GroupFaults& faults) {
  const auto& p = std::get<SimBackendOptions>(o.cameras[0].backend);
  Result<sim::Scene> scene =
      p.scene_file.empty() ? sim::MakePreset(p.preset, p.seed) : sim::ReadScene(p.scene_file);
  if (!scene.ok()) return MakeError("cameras[0].params: " + scene.error().message);
  // The rig renders exactly the configured cameras, in config order.
  sim::Scene s = std::move(*scene);
  std::vector<CalibratedCamera> cams;
  for (size_t i = 0; i < o.cameras.size(); ++i) {
    auto it = std::find_if(s.cameras.begin(), s.cameras.end(), [&](const CalibratedCamera& c) {
      return c.camera.id == o.cameras[i].id;
    });
    if (it == s.cameras.end())
      return MakeError("cameras[" + std::to_string(i) + "].id: camera '" + o.cameras[i].id +
                       "' is not in the sim scene '" + s.name + "'");
    cams.push_back(*it);
  }
  s.cameras = std::move(cams);
  capture::SimRigOptions ro;
  ro.fps = p.fps;
  ro.preload_frames = p.preload_frames;
  ro.pool = PoolFor(o.cameras[0]);
  ro.stop_camera = faults.stop_camera;
  ro.stop_after_frames = faults.stop_after_frames;
  ro.stop_every_frames = faults.stop_every_frames;
  ro.move_camera = faults.move_camera;
  ro.move_from_trigger = faults.move_from_trigger;
  ro.move_mm = faults.move_mm;
  ro.move_deg = faults.move_deg;
  ro.trigger = p.trigger;
  ro.realtime_grid = p.realtime_grid;
  for (const DaemonCameraOptions& cam : o.cameras) ro.rt_priority.push_back(cam.rt_priority);
  if (p.trigger == capture::SimTrigger::kFreerun)
    for (const DaemonCameraOptions& cam : o.cameras) {
      const auto& q = std::get<SimBackendOptions>(cam.backend);
      ro.time_offset_ns.push_back(q.time_offset_ns);
      ro.rate_ppm.push_back(q.rate_ppm);
    }
  std::string why;
  if (!ro.Check(static_cast<int>(s.cameras.size()), &why)) return MakeError(why);
  return std::unique_ptr<CameraGroup>(
      std::make_unique<SimGroup>(std::make_unique<capture::SimRig>(std::move(s), ro)));
}

Result<std::unique_ptr<CameraGroup>> MakeReplay(const DaemonOptions& o) {
  const auto& p = std::get<ReplayBackendOptions>(o.cameras[0].backend);
  for (size_t i = 1; i < o.cameras.size(); ++i) {
    const auto* q = std::get_if<ReplayBackendOptions>(&o.cameras[i].backend);
    if (q->path != p.path || q->fps != p.fps || q->realtime != p.realtime || q->loop != p.loop)
      return MakeError("cameras[" + std::to_string(i) +
                       "].params: replay cameras share one recording; path, fps, realtime and "
                       "loop must equal cameras[0]'s");
  }
  capture::ReplayOptions ro;
  ro.pacing =
      p.realtime ? capture::ReplayPacing::kRealTime : capture::ReplayPacing::kAsFastAsPossible;
  ro.fps = p.fps;
  ro.loop = p.loop;
  ro.pool = PoolFor(o.cameras[0]);
  auto session = capture::ReplaySession::Open(p.path, ro);
  if (!session.ok()) return MakeError("cameras[0].params.path: " + session.error().message);
  std::vector<int> positions;
  for (size_t i = 0; i < o.cameras.size(); ++i) {
    int found = -1;
    std::string have;
    for (int k = 0; k < (*session)->num_cameras(); ++k) {
      const std::string& id = (*session)->folder().cameras[k].camera.id;
      if (id == o.cameras[i].id) found = k;
      have += (k ? ", " : "") + id;
    }
    if (found < 0)
      return MakeError("cameras[" + std::to_string(i) + "].id: camera '" + o.cameras[i].id +
                       "' is not in the recording " + p.path + " (" + have + ")");
    positions.push_back(found);
  }
  return std::unique_ptr<CameraGroup>(
      std::make_unique<ReplayGroup>(std::move(*session), std::move(positions), p.fps, p.realtime));
}

// Free-running cameras (v4l2, libcamera), one source each, started one after the other.
class SourceListGroup final : public CameraGroup {
 public:
  SourceListGroup(std::vector<std::unique_ptr<capture::CameraSource>> sources,
                  std::vector<capture::SourceConfig> configs, double fps, bool free_running)
      : sources_(std::move(sources)),
        configs_(std::move(configs)),
        fps_(fps),
        free_running_(free_running) {}
  ~SourceListGroup() override { JoinRestarts(); }  // before sources_ go (camera_group.h)
  int num_cameras() const override { return static_cast<int>(sources_.size()); }
  capture::CameraSource& camera(int k) override { return *sources_[k]; }
  Status Configure() override {
    for (size_t k = 0; k < sources_.size(); ++k)
      if (auto st = sources_[k]->Configure(configs_[k]); !st.ok()) return st;
    return OkStatus();
  }
  Status Start() override {
    for (auto& s : sources_)
      if (auto st = s->Start(); !st.ok()) {
        (void)Stop();
        return st;
      }
    return OkStatus();
  }
  Status Stop() override {
    for (auto& s : sources_)
      if (s->state() == capture::SourceState::kStreaming ||
          s->state() == capture::SourceState::kError)
        (void)s->Stop();
    return OkStatus();
  }
  double fps() const override { return fps_; }
  bool free_running() const override { return free_running_; }

 private:
  std::vector<std::unique_ptr<capture::CameraSource>> sources_;
  std::vector<capture::SourceConfig> configs_;
  double fps_;
  bool free_running_;
};

// One source per camera from its params (P: V4l2BackendOptions or LibcameraBackendOptions); the
// size is the calibrated one (the config reader filled it in), the period the common fps.
template <typename P, typename MakeSource>
Result<std::unique_ptr<CameraGroup>> MakeFreeRun(const DaemonOptions& o, MakeSource make) {
  std::vector<std::unique_ptr<capture::CameraSource>> sources;
  std::vector<capture::SourceConfig> configs;
  for (size_t k = 0; k < o.cameras.size(); ++k) {
    const P& p = std::get<P>(o.cameras[k].backend);
    sources.push_back(make(p));
    capture::SourceConfig c;
    c.camera_id = o.cameras[k].id;
    c.camera_index = static_cast<int>(k);
    c.width = p.width;
    c.height = p.height;
    c.pool = PoolFor(o.cameras[k]);
    configs.push_back(c);
  }
  const double fps = std::get<P>(o.cameras[0].backend).fps;
  return std::unique_ptr<CameraGroup>(
      std::make_unique<SourceListGroup>(std::move(sources), std::move(configs), fps, true));
}

Result<std::unique_ptr<CameraGroup>> MakeV4l2(const DaemonOptions& o) {
  return MakeFreeRun<V4l2BackendOptions>(o, [](const V4l2BackendOptions& p) {
    capture::V4l2Options v;
    v.device = p.device;
    v.format = *capture::V4l2FormatFromName(p.format);  // the config reader's choices
    v.buffers = p.buffers;
    v.fps = p.fps;
    v.exposure_us = p.exposure_us;
    v.gain = p.gain;
    return std::make_unique<capture::V4l2Source>(v);
  });
}

Result<std::unique_ptr<CameraGroup>> MakeLibcamera(const DaemonOptions& o) {
#ifdef MCT_HAVE_LIBCAMERA
  return MakeFreeRun<LibcameraBackendOptions>(o, [](const LibcameraBackendOptions& p) {
    capture::LibcameraOptions l;
    l.camera = p.camera;
    l.role =
        p.role == "viewfinder" ? capture::LibcameraRole::kViewfinder : capture::LibcameraRole::kRaw;
    l.format = p.format;
    l.buffers = p.buffers;
    l.fps = p.fps;
    l.exposure_us = p.exposure_us;
    l.gain = p.gain;
    return std::make_unique<capture::LibcameraSource>(l);
  });
#else
  (void)o;
  return MakeError(
      "cameras[0].backend: this mctrackd was built without libcamera (libcamera-dev was missing "
      "at build time)");
#endif
}

Result<std::unique_ptr<CameraGroup>> MakeAravis(const DaemonOptions& o) {
  const double fps = std::get<AravisBackendOptions>(o.cameras[0].backend).fps;
  std::vector<std::unique_ptr<capture::CameraSource>> cams;
  std::vector<capture::SourceConfig> configs;
  for (size_t i = 0; i < o.cameras.size(); ++i) {
    const auto& p = std::get<AravisBackendOptions>(o.cameras[i].backend);
    const std::string key = "cameras[" + std::to_string(i) + "]";
    if (p.fps != fps)
      return MakeError(key +
                       ".params.fps: Aravis cameras form one frame set per trigger; fps "
                       "must equal cameras[0]'s");
    const auto& cal = o.calibration.cameras;
    auto it = std::find_if(cal.begin(), cal.end(), [&](const CalibratedCamera& c) {
      return c.camera.id == o.cameras[i].id;
    });
    if (it == cal.end()) return MakeError(key + ".id: not in the calibration");
    capture::SourceConfig c;
    c.camera_id = o.cameras[i].id;
    c.camera_index = static_cast<int>(i);
    c.width = it->camera.width;  // the camera's ROI: the calibrated image size
    c.height = it->camera.height;
    c.pool = PoolFor(o.cameras[i]);
    c.rt_priority = o.cameras[i].rt_priority;  // its capture, trigger and stream threads too
    if (std::string why; !p.Check(&why)) return MakeError(key + ".params: " + why);
    cams.push_back(std::make_unique<capture::AravisSource>(p));
    configs.push_back(c);
  }
  return std::unique_ptr<CameraGroup>(std::make_unique<SourceListGroup>(
      std::move(cams), std::move(configs), fps,
      std::get<AravisBackendOptions>(o.cameras[0].backend).trigger ==
          capture::AravisTrigger::kFreerun));
}

}  // namespace

GroupFaults GroupFaultsFromEnv() {
  GroupFaults f;
  if (const char* v = std::getenv("MCTRACKD_TEST_SIM_STOP_CAMERA")) {
    int k = -1;
    long long n = 0, p = 0;
    if (std::sscanf(v, "%d:%lld:%lld", &k, &n, &p) >= 2) {
      f.stop_camera = k;
      f.stop_after_frames = n;
      f.stop_every_frames = p > 0 ? p : 0;
    }
  }
  if (const char* v = std::getenv("MCTRACKD_TEST_SIM_MOVE_CAMERA")) {
    int k = -1;
    long long n = 0;
    double mm = 0.0, deg = 0.0;
    if (std::sscanf(v, "%d:%lld:%lf:%lf", &k, &n, &mm, &deg) == 4) {
      f.move_camera = k;
      f.move_from_trigger = n;
      f.move_mm = mm;
      f.move_deg = deg;
    }
  }
  return f;
}

Status CameraGroup::RestartCamera(int k) {
  capture::CameraSource& s = camera(k);
  // A camera whose last re-arm failed is `configured` already (Start failed, e.g. a V4L2 node
  // still unplugged): only Start it again.
  if (s.state() != capture::SourceState::kConfigured)
    if (auto st = s.Stop(); !st.ok()) return st;
  if (no_restart_.load()) return OkStatus();  // shutting down (JoinRestarts)
  return s.Start();
}

bool CameraGroup::RestartCameraInBackground(int k, std::function<void(const Status&)> done) {
  std::lock_guard<std::mutex> lock(rearm_mu_);
  if (rearms_.size() <= static_cast<size_t>(k)) rearms_.resize(k + 1);
  if (!rearms_[k]) rearms_[k] = std::make_unique<Rearm>();
  Rearm& r = *rearms_[k];
  if (r.running.load()) return false;
  if (r.thread.joinable()) r.thread.join();  // the previous one has finished
  r.running = true;
  r.thread = std::thread([this, k, &r, done = std::move(done)] {
    const Status st = RestartCamera(k);
    if (done) done(st);
    r.running = false;
  });
  return true;
}

bool CameraGroup::restarting(int k) const {
  std::lock_guard<std::mutex> lock(rearm_mu_);
  return static_cast<size_t>(k) < rearms_.size() && rearms_[k] && rearms_[k]->running.load();
}

CameraGroup::~CameraGroup() {
  for (auto& r : rearms_)
    if (r && r->thread.joinable()) {
      std::fprintf(stderr,
                   "CameraGroup: a re-arm thread outlives its derived group (the derived "
                   "destructor must call JoinRestarts(), camera_group.h)\n");
      std::abort();
    }
}

void CameraGroup::JoinRestarts() {
  no_restart_ = true;
  std::vector<std::thread> threads;
  {
    std::lock_guard<std::mutex> lock(rearm_mu_);
    for (auto& r : rearms_)
      if (r && r->thread.joinable()) threads.push_back(std::move(r->thread));
  }
  for (std::thread& t : threads) t.join();
}

Result<std::unique_ptr<CameraGroup>> MakeCameraGroup(const DaemonOptions& o,
                                                     const GroupFaults& faults) {
  if (o.cameras.empty()) return MakeError("cameras: no camera configured");
  const size_t kind = o.cameras[0].backend.index();
  for (size_t i = 1; i < o.cameras.size(); ++i)
    if (o.cameras[i].backend.index() != kind)
      return MakeError("cameras[" + std::to_string(i) +
                       "].backend: this build runs one backend at a time (cameras[0] is '" +
                       BackendName(o.cameras[0].backend) + "')");
  if (std::holds_alternative<SimBackendOptions>(o.cameras[0].backend)) return MakeSim(o, faults);
  if (std::holds_alternative<ReplayBackendOptions>(o.cameras[0].backend)) return MakeReplay(o);
  if (std::holds_alternative<AravisBackendOptions>(o.cameras[0].backend)) return MakeAravis(o);
  if (std::holds_alternative<V4l2BackendOptions>(o.cameras[0].backend)) return MakeV4l2(o);
  if (std::holds_alternative<LibcameraBackendOptions>(o.cameras[0].backend))
    return MakeLibcamera(o);
  return MakeError(std::string("cameras[0].backend: the '") + BackendName(o.cameras[0].backend) +
                   "' backend is not built into this mctrackd yet (available: sim, replay, aravis, "
                   "v4l2, libcamera)");
}

}  // namespace mct::daemon
