// Simulated camera backend: a SimRig owns one SimSource per scene camera and a trigger thread
// that, every 1/fps, stamps one common trigger time (CLOCK_MONOTONIC ns, = exposure start; the
// instant of the fixed grid t0 + n / fps, ticks the thread woke too late for are skipped) and
// triggers every camera (software-triggered frame sets). Each SimSource has its own capture
// thread that waits for a trigger, optionally sleeps a per-camera delay, and copies the image
// (pre-rendered, or rendered on the spot) into a pool buffer: no allocation per frame when
// preloaded. Trigger n shows scene frame first_frame + n mod K (K = preload_frames, else
// scene.num_frames); FrameMetadata::source_frame carries it for ground truth look-ups.
// Free-running (SimTrigger::kFreerun): no common trigger; camera k exposes on its own grid
// t0 + time_offset_ns[k] + n * period / (1 + rate_ppm[k] * 1e-6), stamped with that instant and
// showing the scene at that time (t0 = scene time 0): unsynchronised cameras with a fixed offset
// and/or a slightly different rate, as webcams are.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "capture/source/camera_source.h"

namespace mct::capture {

enum class SimTrigger { kSoftware, kFreerun };

struct SimCameraOptions {
  int preload_frames = 0;          // K > 0: render K frames at Configure and cycle them
  int64_t time_offset_ns = 0;      // the scene is shown this much later than the frame grid
  int first_frame = 0;             // first scene frame shown
  int64_t delay_ns = 0;            // fault injection: trigger -> delivery latency
  int64_t stop_after_frames = -1;  // fault injection: go silent after this many frames
  // With stop_every_frames = p > 0 the silence instead starts at trigger sequence n + j * p
  // (n = stop_after_frames, j = 0, 1, ...) and lasts until the next Start (a re-arm), so a
  // camera is stopped and restarted periodically on a grid that restarts do not shift.
  int64_t stop_every_frames = 0;
  // Fault injection: from trigger sequence move_from_trigger on (>= 0), the frames are rendered
  // by the moved renderer (SimSource's `moved`: the camera at another pose, a bumped camera).
  int64_t move_from_trigger = -1;
  bool Check(std::string* why = nullptr) const;
};

class SimSource final : public CameraSource {
 public:
  // Borrows scene and renderers (owned by the SimRig, which outlives its sources); `moved`
  // (may be null) renders the frames from options.move_from_trigger on.
  SimSource(const sim::Scene& scene, const sim::Renderer& renderer, int camera_index,
            SimCameraOptions options, const sim::Renderer* moved = nullptr);
  ~SimSource() override;

  // Trigger thread: O(1); queues trigger `sequence` stamped t_ns. A trigger arriving while the
  // previous one has not been picked up yet is ignored (counted as trigger_overruns), as a busy
  // camera would.
  // scene_offset_ns: the scene time shown minus the frame's grid time (free-running: the
  // camera's offset and rate drift; a preloaded camera shows its time_offset_ns instead).
  void Trigger(uint64_t sequence, int64_t t_ns, int64_t scene_offset_ns = 0);
  // Trigger thread: a notice about the rig's trigger thread, shown with this camera's.
  void RigNotice(const std::string& notice) { ReportNotice(notice); }
  int camera_index() const { return camera_index_; }
  int num_preloaded() const { return static_cast<int>(preloaded_.size()); }
  int SceneFrameFor(uint64_t sequence) const;

 protected:
  Status OnConfigure(const SourceConfig& config) override;
  Status OnStart() override;
  void OnStop() override;

 private:
  void Run();
  void Capture(uint64_t sequence, int64_t t_ns, int64_t scene_offset_ns);

  const sim::Scene& scene_;
  const sim::Renderer& renderer_;
  const int camera_index_;
  SimCameraOptions options_;
  const sim::Renderer* moved_ = nullptr;
  std::vector<cv::Mat> preloaded_;        // CV_8UC1, contiguous
  std::vector<cv::Mat> moved_preloaded_;  // the same frames from the moved pose
  bool Moved(uint64_t sequence) const {
    return moved_ && options_.move_from_trigger >= 0 &&
           static_cast<int64_t>(sequence) >= options_.move_from_trigger;
  }
  std::mutex mu_;
  std::condition_variable cv_;
  bool quit_ = false;
  bool pending_ = false;
  uint64_t pending_sequence_ = 0;
  int64_t pending_t_ns_ = 0;
  int64_t pending_scene_offset_ns_ = 0;
  int64_t delivered_ = 0;           // frames produced since Start (for stop_after_frames)
  int64_t start_block_ = kNoBlock;  // stop_every_frames: the grid block of the first trigger
  static constexpr int64_t kNoBlock = INT64_MIN;
  bool Silent(uint64_t sequence);
  std::thread thread_;
};

struct SimRigOptions {
  double fps = 0.0;  // trigger rate; 0 = scene.fps
  int preload_frames = 0;
  int first_frame = 0;
  FramePoolOptions pool;
  int64_t stall_timeout_ns = 250'000'000;  // watchdog per camera (rig thread checks each tick)
  std::vector<int64_t> camera_delay_ns;    // empty or one per camera
  int stop_camera = -1;                    // fault injection: this camera goes silent ...
  int64_t stop_after_frames = 0;           // ... after this many frames
  int64_t stop_every_frames = 0;           // ... and again periodically (SimCameraOptions)
  // Fault injection, a bumped camera: from trigger move_from_trigger on, camera move_camera is
  // rendered from its scene pose rig_from_camera * bump, the bump a turn of move_deg about the
  // camera's own (1, 1, 0)/sqrt(2) axis and a shift of move_mm along its (1, -1, 1)/sqrt(3) (the
  // convention of tests/cli/move_camera.py); whoever calibrated the rig still has the old pose.
  int move_camera = -1;
  int64_t move_from_trigger = 0;
  double move_mm = 0.0;
  double move_deg = 0.0;
  int64_t max_triggers = -1;  // stop after this many (-1: unbounded); freerun: frames
  SimTrigger trigger = SimTrigger::kSoftware;  // kFreerun: each camera on its own clock
  // kSoftware: triggers on the multiples of the period on CLOCK_REALTIME, sequence = realtime /
  // period (so scene frame = that mod K): separate processes (detection nodes on PTP-synchronised
  // hosts, tests/lcm/replay_detections.py) agree on trigger times and scene frames.
  bool realtime_grid = false;
  std::vector<int64_t> time_offset_ns;  // kFreerun: empty or one per camera, |offset| <= 1 s
  std::vector<double> rate_ppm;         // kFreerun: empty or one per camera (needs no preload)
  // Empty or one per camera: SourceConfig::rt_priority of its capture thread; the trigger
  // thread takes the highest given (cameras[i].rt_priority).
  std::vector<std::optional<int>> rt_priority;
  bool Check(int num_cameras, std::string* why = nullptr) const;
};

class SimRig {
 public:
  SimRig(sim::Scene scene, SimRigOptions options);
  ~SimRig();
  SimRig(const SimRig&) = delete;
  SimRig& operator=(const SimRig&) = delete;

  Status Configure();  // configures (and preloads) every camera
  Status Start();      // starts every camera, then the trigger thread
  Status Stop();       // stops the trigger thread, then every camera (streaming or in error)

  int num_cameras() const { return static_cast<int>(sources_.size()); }
  SimSource& camera(int k) { return *sources_[k]; }
  const sim::Scene& scene() const { return scene_; }
  const sim::Renderer& renderer() const { return *renderer_; }
  const SimRigOptions& options() const { return options_; }
  uint64_t triggers_sent() const;
  uint64_t triggers_skipped() const;  // ticks missed because the trigger thread woke too late
  double fps() const { return options_.fps > 0 ? options_.fps : scene_.fps; }

 private:
  void RunTriggers();
  void RunFreeRunning();
  // The watchdog after a trigger sent at now to camera `to` (-1: all): each camera's silence
  // counts from its oldest trigger not yet answered (sent_ns_), not from its last frame.
  void CheckStalls(int64_t now, int to);

  sim::Scene scene_;
  SimRigOptions options_;
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<sim::Renderer> moved_renderer_;  // move_camera >= 0: the scene with it moved
  std::vector<std::unique_ptr<SimSource>> sources_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool quit_ = false;
  bool running_ = false;
  uint64_t sent_ = 0;
  uint64_t skipped_ = 0;
  std::vector<std::deque<int64_t>> sent_ns_;  // per camera, trigger thread only
  std::thread thread_;
};

}  // namespace mct::capture
