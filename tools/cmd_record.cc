// mctrack record --config mctrackd.yaml --out SESSION: records every configured camera,
// synchronised, into a session for `mctrack recalibrate` (capture/record/record_session.h), with
// live coverage guidance on stderr (capture/record/record_coverage.h). Through the running
// mctrackd when its control socket answers (tools/service_client.h: the service records with the
// same writer and sends the session); else standalone: it opens the cameras through the
// daemon's camera group (daemon/camera_group.h). Standalone threads: the camera backends; one
// detection thread per camera (pops its pool, copies the image, detects markers); this thread
// (frame-set assembly, coverage, progress, stop conditions); the session writer (PNGs and index
// files).
#include <signal.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "capture/record/record_coverage.h"
#include "capture/record/record_session.h"
#include "capture/source/frame_set_assembler.h"
#include "config/output_set.h"
#include "core/base/clock.h"
#include "core/markers/detector.h"
#include "daemon/camera_group.h"
#include "daemon/daemon_config.h"
#include "tools/common.h"
#include "tools/service_client.h"

namespace mct::tools {
namespace {

using capture::Coverage;
using capture::CoverageLine;
using capture::CoverageOptions;
using capture::CoverageSummary;
using capture::RecordedFrame;
using capture::RecordedSet;
using capture::SessionWriter;
using capture::SessionWriterCounters;
using capture::SessionWriterOptions;

struct RecordArgs {
  std::string config;
  std::string out;
  double duration_s = 0.0;
  bool until_covered = false;
  bool overwrite = false;
  std::optional<double> marker_size;
  CoverageOptions coverage;
  SessionWriterOptions writer;
  std::string socket;       // "": the config's control.socket / the unit's default
  bool standalone = false;  // never through the service
};

std::atomic<int> g_signal{0};
void OnSignal(int sig) { g_signal.store(sig); }

// Items from the detection threads to the assembler (this thread).
struct Channel {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<capture::FrameSetItem<RecordedFrame>> items;
};

// skip_when_behind (live cameras): a frame is not detected while newer ones wait in the pool,
// so that a slow detection costs detections (the session's images stay whole), not frames.
void DetectLoop(capture::CameraSource& cam, const MarkerDetector& detector, const Camera& model,
                bool skip_when_behind, Channel* ch, const std::atomic<bool>* stop) {
  for (;;) {
    // After the stop the pool still hands out what it queued (Stop drains), then nothing.
    capture::FrameHandle f = cam.frames().PopFor(100'000'000);
    if (!f) {
      if (stop->load()) return;
      continue;
    }
    capture::FrameSetItem<RecordedFrame> item;
    item.camera_index = f.meta().camera_index;
    item.trigger_ns = f.meta().trigger_ns;
    item.payload.meta = f.meta();
    item.payload.image = f.image().clone();
    f.Reset();  // the camera's buffer back at once: only the copy is detected and written
    item.payload.detected = !(skip_when_behind && cam.frames().queued() > 0);
    if (item.payload.detected) detector.Detect(item.payload.image, &model, &item.payload.markers);
    std::lock_guard<std::mutex> lock(ch->mu);
    ch->items.push_back(std::move(item));
    ch->cv.notify_one();
  }
}

Result<DetectionSession> HeaderFor(const DaemonOptions& o, const RecordArgs& a) {
  std::vector<std::string> ids;
  for (const DaemonCameraOptions& cam : o.cameras) ids.push_back(cam.id);
  return capture::SessionHeaderFor(o.calibration, ids, o.detector.markers.dictionary,
                                   a.marker_size.value_or(0.0));
}

class ProgressLine {
 public:
  ProgressLine() : tty_(isatty(STDERR_FILENO) != 0) {}
  // ~2 Hz in place on a terminal, as two lines (the counts; what is missing) each cut to the
  // terminal's width; a plain line every 5 s (or when the advice changes) otherwise.
  void Show(const std::string& line, const std::string& advice, int64_t now) {
    if (tty_) {
      if (now - last_ns_ < 500'000'000) return;
      winsize ws{};
      const size_t width =
          ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 1 ? ws.ws_col : 160;
      const size_t cut = line.rfind(" | ");  // CoverageLine ends with "| missing: ..."
      const std::string counts = line.substr(0, cut), what = line.substr(cut + 3);
      std::fprintf(stderr, "%s\r\033[K%s\n\033[K%s", drawn_ ? "\033[1A" : "",
                   counts.substr(0, width - 1).c_str(), what.substr(0, width - 1).c_str());
      drawn_ = true;
    } else {
      if (now - last_ns_ < 5'000'000'000 && advice == advice_) return;
      std::fprintf(stderr, "record: %s\n", line.c_str());
    }
    advice_ = advice;
    last_ns_ = now;
  }
  void End() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
  }

 private:
  bool tty_;
  bool drawn_ = false;
  int64_t last_ns_ = 0;
  std::string advice_ = "-";
};

// One recording: opened (config, session, cameras), run until a stop condition, then stopped
// and reported. The methods run on the calling thread; the detection threads feed `channel_`.
class Recording {
 public:
  explicit Recording(const RecordArgs& a) : a_(a) {}
  ~Recording() { StopCameras(); }
  Status Open();
  void Run();
  int Finish();

 private:
  int64_t Pump(int wait_ms, bool flush);
  void Handle(capture::AssembledSet<RecordedFrame>& set);
  std::string StopReason(const CoverageSummary& cs, int64_t now);
  void StopCameras();

  const RecordArgs& a_;
  DaemonOptions o_;
  DetectionSession header_;
  std::unique_ptr<SessionWriter> writer_;
  std::unique_ptr<daemon::CameraGroup> group_;
  std::vector<std::unique_ptr<MarkerDetector>> detectors_;
  std::vector<std::string> ids_;
  std::unique_ptr<Coverage> coverage_;
  std::unique_ptr<capture::FrameSetAssembler<RecordedFrame>> assembler_;
  std::vector<capture::AssembledSet<RecordedFrame>> ready_;
  Channel channel_;
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
  int64_t t0_ = 0;
  int64_t sets_emitted_ = 0;
  int64_t sets_incomplete_ = 0;  // a camera missing: not written
  std::string stop_reason_;
  bool fault_ = false;  // stopped by a fault (disk full, camera lost): non-zero exit
};

Status Recording::Open() {
  auto opts = ReadDaemonConfig(a_.config);
  if (!opts.ok()) return opts.error();
  o_ = std::move(*opts);
  auto header = HeaderFor(o_, a_);
  if (!header.ok()) return header.error();
  header_ = std::move(*header);
  // The output is checked (and staged) before any camera opens: an existing SESSION is refused.
  auto writer = SessionWriter::Begin(a_.out, a_.overwrite,
                                     {header_, o_.config_path, o_.calibration_path}, a_.writer);
  if (!writer.ok()) return writer.error();
  writer_ = std::move(*writer);
  auto group = daemon::MakeCameraGroup(o_, daemon::GroupFaultsFromEnv());
  if (!group.ok()) return group.error();
  group_ = std::move(*group);
  daemon::CameraGroup& g = *group_;
  std::vector<std::pair<int, int>> sizes;
  for (int k = 0; k < g.num_cameras(); ++k) {
    auto det = MarkerDetector::Create(o_.detector.markers);
    if (!det.ok()) return det.error();
    detectors_.push_back(std::move(*det));
  }
  if (auto st = g.Configure(); !st.ok()) return MakeError("cameras: " + st.error().message);
  for (int k = 0; k < g.num_cameras(); ++k) {
    ids_.push_back(o_.cameras[k].id);
    sizes.emplace_back(g.camera(k).config().width, g.camera(k).config().height);
  }
  coverage_ = std::make_unique<Coverage>(ids_, sizes, a_.coverage);
  capture::FrameSetAssemblerOptions ao = o_.frame_sets;
  ao.num_cameras = g.num_cameras();
  ao.frame_period_ns = static_cast<int64_t>(1e9 / g.fps());
  ao.grouping =
      g.free_running() ? capture::FrameSetGrouping::kNearest : capture::FrameSetGrouping::kTrigger;
  // Nothing waits for a recorded set, so a set waits up to a second for a camera whose
  // detection ran late (the live deadline would split sets under load); an unpaced replay (as
  // fast as possible) waits for every camera, as in mctrackd.
  ao.deadline_ns = std::max<int64_t>(ao.deadline_ns, g.paced() ? 1'000'000'000 : 10'000'000'000);
  ao.max_pending_sets = std::max(ao.max_pending_sets, g.paced() ? 16 : 256);
  assembler_ = std::make_unique<capture::FrameSetAssembler<RecordedFrame>>(ao);
  ready_.reserve(ao.max_pending_sets + 1);
  if (auto st = g.Start(); !st.ok()) return MakeError("cameras: " + st.error().message);
  for (int k = 0; k < g.num_cameras(); ++k)
    threads_.emplace_back(DetectLoop, std::ref(g.camera(k)), std::cref(*detectors_[k]),
                          std::cref(header_.cameras[k]), g.paced(), &channel_, &stop_);
  t0_ = MonotonicNowNs();
  return OkStatus();
}

void Recording::Handle(capture::AssembledSet<RecordedFrame>& s) {
  if (!s.complete()) {
    ++sets_incomplete_;
    return;
  }
  RecordedSet rs;
  rs.frame = sets_emitted_++;
  rs.t_ns = s.MeanTimeNs();  // free-running cameras: the mean of their stamps
  std::vector<std::vector<MarkerObservation>> markers;
  for (auto& item : s.items) {
    markers.push_back(item->markers);
    rs.cameras.push_back(std::move(*item));
  }
  // A full queue drops the set whole (counted); coverage counts only what the session holds.
  if (writer_->Push(std::move(rs), !group_->paced())) coverage_->Add(markers);
}

// Items of the detection threads into the assembler, the sets it emits to the writer; flush:
// the last call, every pending set out.
int64_t Recording::Pump(int wait_ms, bool flush) {
  std::deque<capture::FrameSetItem<RecordedFrame>> items;
  {
    std::unique_lock<std::mutex> lock(channel_.mu);
    channel_.cv.wait_for(lock, std::chrono::milliseconds(wait_ms),
                         [&] { return !channel_.items.empty(); });
    items.swap(channel_.items);
  }
  const int64_t now = MonotonicNowNs();
  for (auto& item : items) assembler_->Add(std::move(item), now, &ready_);
  flush ? assembler_->Flush(&ready_) : assembler_->Poll(now, &ready_);
  for (auto& s : ready_) {
    Handle(s);
    assembler_->Recycle(std::move(s));
  }
  ready_.clear();
  return now;
}

// Faults first (they set fault_), then the normal ends; "" = go on.
std::string Recording::StopReason(const CoverageSummary& cs, int64_t now) {
  for (int k = 0; k < group_->num_cameras(); ++k)
    if (group_->camera(k).state() == capture::SourceState::kError) {
      fault_ = true;
      return "camera " + ids_[k] + " lost: " + group_->camera(k).error_message();
    }
  if (std::string f = writer_->failure(); !f.empty()) {
    fault_ = true;
    return f;
  }
  if (const int sig = g_signal.load(); sig != 0)
    return sig == SIGINT ? "interrupted (SIGINT)" : "stopped (SIGTERM)";
  if (a_.duration_s > 0.0 && now - t0_ >= static_cast<int64_t>(a_.duration_s * 1e9))
    return "--duration reached";
  if (a_.until_covered && cs.covered) return "covered";
  if (group_->finished()) return "the replayed recording ended";
  return "";
}

void Recording::Run() {
  ProgressLine progress;
  while (stop_reason_.empty()) {
    const int64_t now = Pump(50, false);
    const CoverageSummary cs = coverage_->Summarize();
    progress.Show(CoverageLine(cs), cs.missing, now);
    stop_reason_ = StopReason(cs, now);
  }
  progress.End();
  StopCameras();
  Pump(0, true);  // the frames in flight at the stop (a replay's last sets)
}

void Recording::StopCameras() {
  stop_.store(true);
  if (group_) (void)group_->Stop();
  for (auto& t : threads_) t.join();
  threads_.clear();
}

int Recording::Finish() {
  const double seconds = (MonotonicNowNs() - t0_) * 1e-9;
  uint64_t pool_dropped = 0;
  for (int k = 0; k < group_->num_cameras(); ++k) {
    const auto c = group_->camera(k).counters();
    pool_dropped += c.pool.dropped_oldest + c.pool.no_free_buffer;
  }
  // The sets whose live detection was skipped are detected now, from their PNGs (said below).
  if (auto st = writer_->Finish(detectors_.front().get()); !st.ok())
    return Fail("record", st.error().message);
  const SessionWriterCounters fc = writer_->counters();
  std::printf("%s\n", CoverageLine(coverage_->Summarize()).c_str());
  std::printf(
      "recorded %lld frame sets in %.1f s (%.1f sets/s, %.2f MB/s of PNG) -> %s; not written: "
      "%lld dropped (writer queue full), %lld incomplete (a camera's frame missing); camera "
      "frames dropped before detection: %llu\n",
      static_cast<long long>(fc.sets_written), seconds, fc.sets_written / seconds,
      fc.bytes_written / seconds / 1e6, a_.out.c_str(), static_cast<long long>(fc.sets_dropped),
      static_cast<long long>(sets_incomplete_), static_cast<unsigned long long>(pool_dropped));
  if (fc.sets_undetected > 0)
    std::printf(
        "%lld of the sets written were not detected live (a camera's detection was behind); "
        "%lld of them detected after the stop from their PNGs, detections.jsonl holds %lld "
        "sets\n",
        static_cast<long long>(fc.sets_undetected), static_cast<long long>(fc.sets_detected_after),
        static_cast<long long>(fc.sets_written - fc.sets_undetected + fc.sets_detected_after));
  // Where the time went: the writer's busy share (1.0 = PNG writing is the bottleneck).
  std::printf("writer busy %.1f s of %.1f s (%.1f ms per frame set)\n", fc.write_seconds, seconds,
              fc.sets_written > 0 ? 1e3 * fc.write_seconds / fc.sets_written : 0.0);
  std::printf("stopped: %s\n", stop_reason_.c_str());
  if (fault_)
    return Fail("record", "stopped: " + stop_reason_ + "; " + a_.out + " holds the " +
                              std::to_string(fc.sets_written) +
                              " complete frame sets recorded before");
  return 0;
}

int Record(const RecordArgs& a) {
  if (std::string why; !a.coverage.Check(&why) || !a.writer.Check(&why)) return Fail("record", why);
  if (!(a.duration_s >= 0.0)) return Fail("record", "--duration must be >= 0");
  if (a.marker_size && !(*a.marker_size > 0.0 && std::isfinite(*a.marker_size)))
    return Fail("record", "--marker-size must be > 0 (metres)");
  if (!a.standalone) {
    // Through the running service when its socket answers; else standalone (said on stderr).
    auto o = ReadDaemonConfig(a.config);
    if (!o.ok()) return Fail("record", o.error().message);
    const std::string socket = a.socket.empty() ? ClientControlSocket(o->control) : a.socket;
    bool absent = false;
    auto fd = ConnectService(socket, &absent);
    if (fd.ok()) {
      std::fprintf(stderr, "record: through the running mctrackd (%s)\n", socket.c_str());
      return RecordThroughService(*fd, {a.out, a.overwrite, a.duration_s, a.until_covered,
                                        a.coverage.min_pair_observations});
    }
    if (!absent) return Fail("record", "mctrackd's control socket: " + fd.error().message);
    std::fprintf(stderr, "record: standalone: no mctrackd at %s\n", socket.c_str());
  }
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  Recording r(a);
  if (auto st = r.Open(); !st.ok()) return Fail("record", st.error().message);
  r.Run();
  return r.Finish();
}

}  // namespace

void RegisterRecord(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<RecordArgs>();
  CLI::App* sub = app.add_subcommand(
      "record",
      "Record every camera of a mctrackd config, synchronised, into a session for `mctrack "
      "recalibrate` (layout A: SESSION/<k>/calib.xml, SESSION/<k>/<n>.png, timestamps.csv; plus "
      "cameras.yaml, frames.csv, detections.jsonl, copies of the config and calibration). "
      "Through the running mctrackd when its control socket answers (the service records and "
      "sends the session here; you must be in group mctrack), else standalone: this process "
      "opens the cameras (stderr says which). Markers are detected "
      "live and a progress line on stderr says what the recording still lacks (per camera "
      "markers and image area, shared observations per camera pair, graph connectivity). Stops "
      "at --duration, when --until-covered is met, or on Ctrl-C (exit 0); on a full disk or a "
      "lost camera it stops, keeps the session up to its last complete frame set and exits 1. "
      "Format: docs/formats.md, \"Recorded sessions\".");
  sub->add_option("--config", a->config, "mctrackd config (cameras, calibration, detector)")
      ->required();
  sub->add_option("--out", a->out,
                  "Session folder to create (an existing one is refused unless --overwrite)")
      ->required();
  sub->add_option("--duration", a->duration_s, "Stop after S seconds (0: no limit)")
      ->capture_default_str();
  sub->add_flag("--until-covered", a->until_covered,
                "Stop once every camera is connected through pairs with >= "
                "--min-pair-observations shared observations and every marker was seen by "
                ">= 2 cameras");
  sub->add_option("--min-pair-observations", a->coverage.min_pair_observations,
                  "Shared observations each needed camera pair must reach for --until-covered")
      ->capture_default_str();
  sub->add_option("--marker-size", a->marker_size,
                  "Default marker side (m) in detections.jsonl (default: the calibration's most "
                  "common size)");
  sub->add_option("--queue-sets", a->writer.queue_sets,
                  "Frame sets waiting for the PNG writer before new sets are dropped whole")
      ->capture_default_str();
  sub->add_option("--free-space-margin", a->writer.free_space_margin,
                  "Stop (disk full) before a frame set when less than this many times the last "
                  "set's size is free; 0: write until a write fails")
      ->capture_default_str();
  sub->add_option("--socket", a->socket,
                  "mctrackd's control socket (default: the config's control.socket, else "
                  "/run/mctrack/control.sock)");
  sub->add_flag("--standalone", a->standalone,
                "Open the cameras in this process even if mctrackd answers on its socket");
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->callback([a, exit_code] { *exit_code = Record(*a); });
}

}  // namespace mct::tools
