#include "daemon/camera_group.h"

#include <string>
#include <utility>

#include "capture/aravis/aravis_source.h"
#include "capture/sim/scene.h"
#include "capture/source/replay_source.h"
#include "capture/source/sim_source.h"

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
  int num_cameras() const override { return rig_->num_cameras(); }
  capture::CameraSource& camera(int k) override { return rig_->camera(k); }
  Status Configure() override { return rig_->Configure(); }
  Status Start() override { return rig_->Start(); }
  Status Stop() override { return rig_->Stop(); }
  double fps() const override { return rig_->fps(); }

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

// Aravis cameras: independent sources (each with its own software-trigger thread on the common
// CLOCK_MONOTONIC grid, see aravis_source.h); the group only starts and stops them together.
class AravisGroup final : public CameraGroup {
 public:
  AravisGroup(std::vector<std::unique_ptr<capture::AravisSource>> cams,
              std::vector<capture::SourceConfig> configs, double fps)
      : cams_(std::move(cams)), configs_(std::move(configs)), fps_(fps) {}
  int num_cameras() const override { return static_cast<int>(cams_.size()); }
  capture::CameraSource& camera(int k) override { return *cams_[k]; }
  Status Configure() override {
    for (size_t k = 0; k < cams_.size(); ++k)
      if (auto st = cams_[k]->Configure(configs_[k]); !st.ok()) return st;
    return OkStatus();
  }
  Status Start() override {
    for (auto& c : cams_)
      if (auto st = c->Start(); !st.ok()) return st;
    return OkStatus();
  }
  Status Stop() override {
    for (auto& c : cams_)
      if (c->state() == capture::SourceState::kStreaming ||
          c->state() == capture::SourceState::kError)
        (void)c->Stop();
    return OkStatus();
  }
  double fps() const override { return fps_; }

 private:
  std::vector<std::unique_ptr<capture::AravisSource>> cams_;
  std::vector<capture::SourceConfig> configs_;
  double fps_;
};

Result<std::unique_ptr<CameraGroup>> MakeAravis(const DaemonOptions& o) {
  const double fps = std::get<AravisBackendOptions>(o.cameras[0].backend).fps;
  std::vector<std::unique_ptr<capture::AravisSource>> cams;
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
    if (std::string why; !p.Check(&why)) return MakeError(key + ".params: " + why);
    cams.push_back(std::make_unique<capture::AravisSource>(p));
    configs.push_back(c);
  }
  return std::unique_ptr<CameraGroup>(
      std::make_unique<AravisGroup>(std::move(cams), std::move(configs), fps));
}

}  // namespace

Status CameraGroup::RestartCamera(int k) {
  capture::CameraSource& s = camera(k);
  if (auto st = s.Stop(); !st.ok()) return st;
  return s.Start();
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
  return MakeError(
      std::string("cameras[0].backend: the '") + BackendName(o.cameras[0].backend) +
      "' backend is not built into this mctrackd yet (available: sim, replay, aravis)");
}

}  // namespace mct::daemon
