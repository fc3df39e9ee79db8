// mctrack record --config mctrackd.yaml --out SESSION: records every configured camera,
// synchronised, into a session for `mctrack recalibrate` (tools/record_session.h), with live
// coverage guidance on stderr (tools/record_coverage.h). Standalone: it opens the cameras
// through the daemon's camera group (daemon/camera_group.h), so mctrackd must not be running
// on the same cameras.
// Threads: the camera backends; one detection thread per camera (pops its pool, copies the
// image, detects markers); this thread (frame-set assembly, coverage, progress, stop
// conditions); the session writer (PNGs and index files).
#include <signal.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "capture/source/frame_set_assembler.h"
#include "config/output_set.h"
#include "core/base/clock.h"
#include "core/markers/detector.h"
#include "daemon/camera_group.h"
#include "daemon/daemon_config.h"
#include "tools/common.h"
#include "tools/record_coverage.h"
#include "tools/record_session.h"

namespace mct::tools {
namespace {

struct RecordArgs {
  std::string config;
  std::string out;
  double duration_s = 0.0;
  bool until_covered = false;
  bool overwrite = false;
  std::optional<double> marker_size;
  CoverageOptions coverage;
  SessionWriterOptions writer;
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

// The session's detections header: the config's cameras (folder order), dictionary, and the
// marker sizes of the calibration's objects (the most common one as the default).
Result<DetectionSession> HeaderFor(const DaemonOptions& o, const RecordArgs& a) {
  DetectionSession d;
  d.dictionary = o.detector.markers.dictionary;
  std::map<double, int> count;
  for (const RigidObject& ob : o.calibration.objects)
    for (const MarkerPlacement& m : ob.markers) {
      d.marker_sizes[m.id] = m.size;
      ++count[m.size];
    }
  double best = 0.0;
  int most = 0;
  for (const auto& [size, n] : count)
    if (n > most) best = size, most = n;
  d.marker_size = a.marker_size.value_or(best);
  if (!(d.marker_size > 0.0))
    return MakeError("the calibration lists no marker: give --marker-size (metres)");
  for (auto it = d.marker_sizes.begin(); it != d.marker_sizes.end();)
    it = it->second == d.marker_size ? d.marker_sizes.erase(it) : std::next(it);
  for (const DaemonCameraOptions& cam : o.cameras)
    d.cameras.push_back(o.calibration.cameras[o.calibration.CameraIndex(cam.id)].camera);
  return d;
}

class ProgressLine {
 public:
  ProgressLine() : tty_(isatty(STDERR_FILENO) != 0) {}
  // ~2 Hz in place on a terminal; a plain line every 5 s (or when the advice changes) otherwise.
  void Show(const std::string& line, const std::string& advice, int64_t now) {
    if (tty_) {
      if (now - last_ns_ < 500'000'000) return;
      winsize ws{};
      size_t width = ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 ? ws.ws_col : 160;
      std::fprintf(stderr, "\r\033[K%s", line.substr(0, width - 1).c_str());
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

struct RunSummary {
  int64_t sets_emitted = 0;
  int64_t sets_incomplete = 0;  // a camera missing: not written
  std::string stop_reason;
  bool fault = false;  // stopped by a fault (disk full, camera lost): non-zero exit
};

int Record(const RecordArgs& a) {
  const std::string cmd = "record";
  if (std::string why; !a.coverage.Check(&why) || !a.writer.Check(&why)) return Fail(cmd, why);
  if (!(a.duration_s >= 0.0)) return Fail(cmd, "--duration must be >= 0");
  auto opts = ReadDaemonConfig(a.config);
  if (!opts.ok()) return Fail(cmd, opts.error().message);
  const DaemonOptions& o = *opts;
  auto header = HeaderFor(o, a);
  if (!header.ok()) return Fail(cmd, header.error().message);
  // The output is checked (and staged) before any camera opens: an existing SESSION is refused.
  SessionHeader sh{*header, o.config_path, o.calibration_path};
  auto writer = SessionWriter::Begin(a.out, a.overwrite, sh, a.writer);
  if (!writer.ok()) return Fail(cmd, writer.error().message);
  auto group = daemon::MakeCameraGroup(o, daemon::GroupFaultsFromEnv());
  if (!group.ok()) return Fail(cmd, group.error().message);
  daemon::CameraGroup& g = **group;
  const int n = g.num_cameras();
  std::vector<std::unique_ptr<MarkerDetector>> detectors;
  for (int k = 0; k < n; ++k) {
    auto det = MarkerDetector::Create(o.detector.markers);
    if (!det.ok()) return Fail(cmd, det.error().message);
    detectors.push_back(std::move(*det));
  }
  if (auto st = g.Configure(); !st.ok()) return Fail(cmd, "cameras: " + st.error().message);
  std::vector<std::string> ids;
  std::vector<std::pair<int, int>> sizes;
  for (int k = 0; k < n; ++k) {
    ids.push_back(o.cameras[k].id);
    sizes.emplace_back(g.camera(k).config().width, g.camera(k).config().height);
  }
  Coverage coverage(ids, sizes, a.coverage);
  capture::FrameSetAssemblerOptions ao = o.frame_sets;
  ao.num_cameras = n;
  ao.frame_period_ns = static_cast<int64_t>(1e9 / g.fps());
  ao.grouping =
      g.free_running() ? capture::FrameSetGrouping::kNearest : capture::FrameSetGrouping::kTrigger;
  // Nothing waits for a recorded set, so a set waits up to a second for a camera whose
  // detection ran late (the live deadline would split sets under load).
  // An unpaced replay (as fast as possible) waits for every camera, as in mctrackd.
  ao.deadline_ns = std::max<int64_t>(ao.deadline_ns, g.paced() ? 1'000'000'000 : 10'000'000'000);
  ao.max_pending_sets = std::max(ao.max_pending_sets, g.paced() ? 16 : 256);
  capture::FrameSetAssembler<RecordedFrame> assembler(ao);

  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  if (auto st = g.Start(); !st.ok()) return Fail(cmd, "cameras: " + st.error().message);
  Channel ch;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int k = 0; k < n; ++k) {
    const Camera& model = header->cameras[k];
    threads.emplace_back(DetectLoop, std::ref(g.camera(k)), std::cref(*detectors[k]),
                         std::cref(model), g.paced(), &ch, &stop);
  }
  const int64_t t0 = MonotonicNowNs();
  RunSummary run;
  ProgressLine progress;
  std::vector<capture::AssembledSet<RecordedFrame>> ready;
  ready.reserve(ao.max_pending_sets + 1);
  auto handle = [&](capture::AssembledSet<RecordedFrame>& s) {
    if (!s.complete()) {
      ++run.sets_incomplete;
      return;
    }
    RecordedSet rs;
    rs.frame = run.sets_emitted++;
    rs.t_ns = s.trigger_ns;
    std::vector<std::vector<MarkerObservation>> markers;
    for (auto& item : s.items) {
      markers.push_back(item->markers);
      rs.cameras.push_back(std::move(*item));
    }
    // A full queue drops the set whole (counted); coverage counts only what the session holds.
    if ((*writer)->Push(std::move(rs), !g.paced())) coverage.Add(markers);
  };
  // Items of the detection threads into the assembler, the sets it emits to the writer;
  // flush: the last call, every pending set out.
  auto pump = [&](int wait_ms, bool flush) {
    std::deque<capture::FrameSetItem<RecordedFrame>> items;
    {
      std::unique_lock<std::mutex> lock(ch.mu);
      ch.cv.wait_for(lock, std::chrono::milliseconds(wait_ms), [&] { return !ch.items.empty(); });
      items.swap(ch.items);
    }
    const int64_t now = MonotonicNowNs();
    for (auto& item : items) assembler.Add(std::move(item), now, &ready);
    flush ? assembler.Flush(&ready) : assembler.Poll(now, &ready);
    for (auto& s : ready) {
      handle(s);
      assembler.Recycle(std::move(s));
    }
    ready.clear();
    return now;
  };
  while (run.stop_reason.empty()) {
    const int64_t now = pump(50, false);
    const CoverageSummary cs = coverage.Summarize();
    progress.Show(CoverageLine(cs), cs.missing, now);
    for (int k = 0; k < n && run.stop_reason.empty(); ++k)
      if (g.camera(k).state() == capture::SourceState::kError) {
        run.stop_reason = "camera " + ids[k] + " lost: " + g.camera(k).error_message();
        run.fault = true;
      }
    if (!run.stop_reason.empty()) break;
    if (std::string f = (*writer)->failure(); !f.empty()) {
      run.stop_reason = f;
      run.fault = true;
    } else if (g_signal.load() != 0) {
      run.stop_reason = g_signal.load() == SIGINT ? "interrupted (SIGINT)" : "stopped (SIGTERM)";
    } else if (a.duration_s > 0.0 && now - t0 >= static_cast<int64_t>(a.duration_s * 1e9)) {
      run.stop_reason = "--duration reached";
    } else if (a.until_covered && cs.covered) {
      run.stop_reason = "covered";
    } else if (g.finished()) {
      run.stop_reason = "the replayed recording ended";
    }
  }
  progress.End();
  stop.store(true);
  (void)g.Stop();
  for (auto& t : threads) t.join();
  pump(0, true);  // the frames in flight at the stop (a replay's last sets)
  const double seconds = (MonotonicNowNs() - t0) * 1e-9;
  uint64_t pool_dropped = 0;
  for (int k = 0; k < n; ++k) {
    const auto c = g.camera(k).counters();
    pool_dropped += c.pool.dropped_oldest + c.pool.no_free_buffer;
  }
  if (auto st = (*writer)->Finish(); !st.ok()) return Fail(cmd, st.error().message);
  const SessionWriterCounters fc = (*writer)->counters();
  const CoverageSummary cs = coverage.Summarize();
  std::printf("%s\n", CoverageLine(cs).c_str());
  std::printf(
      "recorded %lld frame sets in %.1f s (%.1f sets/s, %.2f MB/s of PNG) -> %s; not written: "
      "%lld dropped (writer queue full), %lld incomplete (a camera's frame missing); camera "
      "frames dropped before detection: %llu\n",
      static_cast<long long>(fc.sets_written), seconds, fc.sets_written / seconds,
      fc.bytes_written / seconds / 1e6, a.out.c_str(), static_cast<long long>(fc.sets_dropped),
      static_cast<long long>(run.sets_incomplete), static_cast<unsigned long long>(pool_dropped));
  if (fc.sets_undetected > 0)
    std::printf(
        "%lld of the sets written have no line in detections.jsonl (a camera's live "
        "detection was skipped while it was behind; recalibrate SESSION detects them)\n",
        static_cast<long long>(fc.sets_undetected));
  // Where the time went: the writer's busy share (1.0 = PNG writing is the bottleneck).
  std::printf("writer busy %.1f s of %.1f s (%.1f ms per frame set)\n", fc.write_seconds, seconds,
              fc.sets_written > 0 ? 1e3 * fc.write_seconds / fc.sets_written : 0.0);
  std::printf("stopped: %s\n", run.stop_reason.c_str());
  if (run.fault)
    return Fail(cmd, "stopped: " + run.stop_reason + "; " + a.out + " holds the " +
                         std::to_string(fc.sets_written) + " complete frame sets recorded before");
  return 0;
}

}  // namespace

void RegisterRecord(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<RecordArgs>();
  CLI::App* sub = app.add_subcommand(
      "record",
      "Record every camera of a mctrackd config, synchronised, into a session for `mctrack "
      "recalibrate` (layout A: SESSION/<k>/calib.xml, SESSION/<k>/<n>.png, timestamps.csv; plus "
      "cameras.yaml, frames.csv, detections.jsonl, copies of the config and calibration). "
      "Standalone: opens the cameras itself, so stop mctrackd first. Markers are detected "
      "live and a progress line on stderr says what the recording still lacks (per camera "
      "markers and image area, shared observations per camera pair, graph connectivity). Stops "
      "at --duration, when --until-covered is met, or on Ctrl-C (exit 0); on a full disk or a "
      "lost camera it stops, keeps the session up to its last complete frame set and exits 1. "
      "Format: docs/formats.md, \"Recorded sessions\".");
  sub->add_option("--config", a->config, "mctrackd config (cameras, calibration, detector)")
      ->required();
  sub->add_option("--out", a->out, "Session folder to create (refused if it exists)")->required();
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
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->callback([a, exit_code] { *exit_code = Record(*a); });
}

}  // namespace mct::tools
