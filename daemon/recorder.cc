#include "daemon/recorder.h"

#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <thread>

#include <spdlog/spdlog.h>

#include "capture/imageio/image_io.h"
#include "capture/record/session_transfer.h"
#include "core/base/clock.h"
#include "daemon/snapshot.h"

namespace fs = std::filesystem;

namespace mct::daemon {
namespace {

// What the client sent while a recording runs: "" nothing, "stop", or "gone" (closed / junk).
std::string ClientSays(int fd, std::string* buf) {
  char tmp[256];
  const ssize_t n = ::recv(fd, tmp, sizeof(tmp), MSG_DONTWAIT);
  if (n == 0) return "gone";
  if (n < 0) return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? "" : "gone";
  buf->append(tmp, static_cast<size_t>(n));
  const size_t nl = buf->find('\n');
  if (nl == std::string::npos) return buf->size() > 64 ? "gone" : "";
  const std::string line = buf->substr(0, nl);
  buf->erase(0, nl + 1);
  return line == "stop" ? "stop" : "gone";
}

// Unique within the process: two short recordings can start in the same second, and a session
// whose hand-over failed stays behind under its name.
std::string SessionName() {
  static std::atomic<int> sequence{0};
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  return "record-" + std::to_string(std::chrono::duration_cast<std::chrono::seconds>(now).count()) +
         "-" + std::to_string(::getpid()) + "-" + std::to_string(sequence.fetch_add(1));
}

}  // namespace

std::string RecordRequest::Parse(const std::string& args) {
  std::istringstream in(args);
  std::string kv;
  while (in >> kv) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) return "'" + kv + "' is not key=value";
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0' || !std::isfinite(x)) return k + ": not a number";
    if (k == "duration_s" && x >= 0 && x <= 86400) {
      duration_s = x;
    } else if (k == "until_covered" && (x == 0 || x == 1)) {
      until_covered = x == 1;
    } else if (k == "min_pair_observations" && x >= 1 && x <= 1e9 && x == std::floor(x)) {
      min_pair_observations = static_cast<int>(x);
    } else {
      return "'" + kv + "': unknown key or out of range";
    }
  }
  return "";
}

Recorder::Recorder(RecorderOptions options, std::function<std::string(int)> camera_error)
    : options_(std::move(options)),
      camera_error_(std::move(camera_error)),
      snapshot_wanted_(new std::atomic<bool>[options_.camera_ids.size()]) {
  for (size_t k = 0; k < options_.camera_ids.size(); ++k) snapshot_wanted_[k] = false;
}

Recorder::~Recorder() = default;

void Recorder::OnSet(capture::AssembledSet<CameraDetections>& set) {
  const int n = static_cast<int>(set.items.size());
  // A fusion node's sets also hold received cameras (after its own): no pictures of those.
  const int n_own = std::min(n, static_cast<int>(options_.camera_ids.size()));
  bool any_snapshot = false;
  for (int k = 0; k < n_own; ++k)
    any_snapshot |= snapshot_wanted_[k].load(std::memory_order_relaxed);
  const bool recording = recording_.load(std::memory_order_relaxed);
  if (!any_snapshot && !recording) return;
  std::lock_guard<std::mutex> lock(mu_);
  if (any_snapshot)
    for (int k = 0; k < n_own; ++k)
      if (set.items[k]) TakeSnapshot(k, *set.items[k], recording);
  if (!recording || !writer_) return;
  bool whole = set.complete();
  for (int k = 0; whole && k < n; ++k) whole = !set.items[k]->image.empty();
  if (!whole) {
    sets_incomplete_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  capture::RecordedSet rs;
  rs.frame = next_frame_++;
  rs.t_ns = set.MeanTimeNs();
  rs.cameras.resize(n);
  std::vector<std::vector<MarkerObservation>> markers(n);
  for (int k = 0; k < n; ++k) {
    CameraDetections& d = *set.items[k];
    capture::RecordedFrame& f = rs.cameras[k];
    f.meta.camera_id = options_.camera_ids[k];
    f.meta.camera_index = k;
    f.meta.sequence = d.sequence;
    f.meta.trigger_ns = d.trigger_ns;
    f.meta.arrival_ns = d.arrival_ns;
    f.meta.source_frame = d.source_frame;
    f.meta.width = d.image.cols;
    f.meta.height = d.image.rows;
    f.meta.stride = static_cast<int>(d.image.step[0]);
    f.image = std::move(d.image);
    f.markers = d.markers;
    markers[k] = d.markers;
  }
  // Never waits: a full writer queue drops this set whole (the writer counts it).
  if (writer_->Push(std::move(rs), false)) pending_.push_back(std::move(markers));
}

void Recorder::OnFrame(CameraDetections& d) {
  const int k = d.camera;
  if (k < 0 || k >= static_cast<int>(options_.camera_ids.size()) ||
      !snapshot_wanted_[k].load(std::memory_order_relaxed))
    return;
  std::lock_guard<std::mutex> lock(mu_);
  TakeSnapshot(k, d, false);
}

void Recorder::TakeSnapshot(int k, CameraDetections& d, bool copy) {
  if (!snapshot_wanted_[k].load() || d.image.empty()) return;
  snapshot_image_ = copy ? d.image.clone() : std::move(d.image);
  snapshot_markers_ = d.markers;
  snapshot_camera_ = k;
  snapshot_wanted_[k] = false;
  snapshot_cv_.notify_all();
}

void Recorder::Handle(const std::string& request, const PeerCredentials& peer,
                      ControlConnection& c) {
  const size_t sp = request.find(' ');
  const std::string verb = request.substr(0, sp);
  const std::string args = sp == std::string::npos ? "" : request.substr(sp + 1);
  if (verb == "record") {
    RecordRequest r;
    if (std::string why = r.Parse(args); !why.empty()) {
      c.Send("error: record: " + why + "\n");
      return;
    }
    Record(r, peer, c);
  } else if (verb == "snapshot") {
    if (args.rfind("camera=", 0) != 0) {
      c.Send("error: snapshot: expected 'snapshot camera=ID'\n");
      return;
    }
    Snapshot(args.substr(7), c);
  } else if (verb == "ping") {
    c.Send("ok mctrackd\n");
  } else {
    c.Send("error: unknown request '" + verb.substr(0, 64) + "' (record, snapshot, ping)\n");
  }
}

std::string Recorder::StopReason(const RecordRequest& r, const capture::CoverageSummary& cs,
                                 int64_t start_ns, ControlConnection& c, std::string* said_buf,
                                 bool* fault, bool* gone) {
  const std::string said = ClientSays(c.fd(), said_buf);
  if (said == "gone") {
    *gone = *fault = true;
    return "the client went away";
  }
  for (size_t k = 0; k < options_.camera_ids.size(); ++k)
    if (std::string e = camera_error_(static_cast<int>(k)); !e.empty()) {
      *fault = true;
      return "camera " + options_.camera_ids[k] + " lost: " + e;
    }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (std::string f = writer_->failure(); !f.empty()) {
      *fault = true;
      return f;
    }
  }
  if (c.stopping()) {
    *fault = true;
    return "mctrackd is stopping";
  }
  if (said == "stop") return "stopped by the client";
  if (r.duration_s > 0 && MonotonicNowNs() - start_ns >= static_cast<int64_t>(r.duration_s * 1e9))
    return "--duration reached";
  if (r.until_covered && cs.covered) return "covered";
  return "";
}

void Recorder::Record(const RecordRequest& r, const PeerCredentials& peer, ControlConnection& c) {
  if (busy_.exchange(true)) {
    c.Send("error: a recording is already running in mctrackd (one at a time); wait for it\n");
    return;
  }
  // Released before the last word to the client: a client told "ok" (or the error) may ask for
  // the next recording at once and must not be refused as busy.
  struct Release {
    std::atomic<bool>* b;
    void Now() { b->store(false); }
    ~Release() { Now(); }
  } release{&busy_};
  if (!options_.unavailable.empty()) {
    c.Send("error: mctrackd cannot record: " + options_.unavailable + "\n");
    return;
  }
  if (options_.sessions_dir.empty()) {
    c.Send(
        "error: mctrackd has no state directory ($STATE_DIRECTORY, the unit's "
        "StateDirectory=mctrack) to record into\n");
    return;
  }
  const std::string dir = options_.sessions_dir + "/" + SessionName();
  capture::SessionHeader header = options_.header;
  if (options_.response_gamma) header.detections.response_gamma = options_.response_gamma();
  auto writer = capture::SessionWriter::Begin(dir, false, header, options_.writer);
  if (!writer.ok()) {
    c.Send("error: " + writer.error().message + "\n");
    return;
  }
  capture::CoverageOptions co;
  co.min_pair_observations = r.min_pair_observations;
  capture::Coverage coverage(options_.camera_ids, options_.image_sizes, co);
  spdlog::info("record: started for uid {} into {}", peer.uid, dir);
  c.Send("info: recording in mctrackd into " + dir + "\n");
  {
    std::lock_guard<std::mutex> lock(mu_);
    writer_ = writer->get();
    next_frame_ = 0;
    pending_.clear();
  }
  const int64_t start = MonotonicNowNs(), incomplete0 = sets_incomplete_.load();
  recording_.store(true);
  std::string reason, said_buf;
  bool fault = false, gone = false;
  int64_t last_progress = start;
  std::vector<std::vector<std::vector<MarkerObservation>>> taken;
  while (reason.empty()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    {
      std::lock_guard<std::mutex> lock(mu_);
      taken.swap(pending_);
    }
    for (const auto& set : taken) coverage.Add(set);
    taken.clear();
    const capture::CoverageSummary cs = coverage.Summarize();
    const int64_t now = MonotonicNowNs();
    if (now - last_progress >= static_cast<int64_t>(options_.progress_period_s * 1e9)) {
      if (!c.Send("progress: " + capture::CoverageLine(cs) + "\n")) {
        gone = fault = true;
        reason = "the client went away";
        break;
      }
      last_progress = now;
    }
    reason = StopReason(r, cs, start, c, &said_buf, &fault, &gone);
  }
  recording_.store(false);
  {
    std::lock_guard<std::mutex> lock(mu_);
    writer_ = nullptr;  // the tracker pushes no more
    for (const auto& set : pending_) coverage.Add(set);
    pending_.clear();
  }
  const double seconds = (MonotonicNowNs() - start) * 1e-9;  // recording time, not the flush
  const Status finished = (*writer)->Finish();
  const capture::SessionWriterCounters wc = (*writer)->counters();
  spdlog::log(fault ? spdlog::level::warn : spdlog::level::info,
              "record: stopped after {:.1f} s: {}; {} frame sets written, {} dropped (writer "
              "queue full), {} incomplete",
              seconds, reason, wc.sets_written, wc.sets_dropped,
              sets_incomplete_.load() - incomplete0);
  std::error_code ec;
  if (gone) {
    release.Now();  // before the sessions directory empties: whoever sees it empty may record
    fs::remove_all(dir, ec);
    spdlog::warn("record: {} deleted (nobody to hand it to)", dir);
    return;
  }
  if (!finished.ok()) {
    release.Now();
    c.Send("error: stopped: " + reason + "; " + finished.error().message + "\n");
    return;
  }
  char summary[400];
  std::snprintf(summary, sizeof(summary),
                "summary: recorded %lld frame sets in %.1f s (%.1f sets/s, %.2f MB/s of PNG); "
                "not written: %lld dropped (writer queue full), %lld incomplete (a camera's "
                "frame missing)\n",
                static_cast<long long>(wc.sets_written), seconds, wc.sets_written / seconds,
                wc.bytes_written / seconds / 1e6, static_cast<long long>(wc.sets_dropped),
                static_cast<long long>(sets_incomplete_.load() - incomplete0));
  bool ok = c.Send("coverage: " + capture::CoverageLine(coverage.Summarize()) + "\n") &&
            c.Send(summary) && c.Send("stopped: " + reason + "\n") &&
            (!fault || c.Send("fault: " + reason + "\n"));
  Status sent = ok ? capture::SendFolder(c.fd(), dir) : Status(MakeError("the client went away"));
  if (sent.ok()) {
    capture::LineReader in(c.fd());
    // Stopping: the unit's TimeoutStopSec (5 s) bounds how long the tool may take.
    auto ack = in.ReadLine(c.stopping() ? 3'000 : 60'000, 64);
    if (ack.ok() && *ack == "received") {
      fs::remove_all(dir, ec);
      spdlog::info("record: handed over and deleted {}", dir);
      release.Now();
      c.Send("ok\n");
      return;
    }
    sent = MakeError(ack.ok() ? "unexpected '" + *ack + "'" : ack.error().message);
  }
  spdlog::warn("record: the hand-over failed ({}); the session stays in {}", sent.error().message,
               dir);
}

void Recorder::Snapshot(const std::string& camera, ControlConnection& c) {
  int k = -1;
  for (size_t i = 0; i < options_.camera_ids.size(); ++i)
    if (options_.camera_ids[i] == camera) k = static_cast<int>(i);
  if (k < 0) {
    std::string ids;
    for (const auto& id : options_.camera_ids) ids += (ids.empty() ? "" : ", ") + id;
    c.Send("error: snapshot: no camera '" + camera.substr(0, 64) + "' (" + ids + ")\n");
    return;
  }
  if (options_.sessions_dir.empty()) {  // before waiting for a frame: nowhere to write it
    c.Send("error: snapshot: mctrackd has no state directory ($STATE_DIRECTORY) to write in\n");
    return;
  }
  std::lock_guard<std::mutex> one(snapshot_mu_);
  cv::Mat image;
  std::vector<MarkerObservation> markers;
  {
    std::unique_lock<std::mutex> lock(mu_);
    snapshot_camera_ = -1;
    snapshot_wanted_[k] = true;
    const bool got =
        snapshot_cv_.wait_for(lock, std::chrono::duration<double>(options_.snapshot_timeout_s),
                              [&] { return snapshot_camera_ == k; });
    snapshot_wanted_[k] = false;
    if (!got) {
      c.Send("error: snapshot: no frame of " + camera + " within " +
             std::to_string(options_.snapshot_timeout_s) + " s\n");
      return;
    }
    image = std::move(snapshot_image_);
    markers = std::move(snapshot_markers_);
  }
  const SnapshotPicture pic = RenderSnapshot(camera, image, markers);
  // The PNG codec writes files (capture/imageio): a folder of one file, sent like a session.
  const std::string dir = options_.sessions_dir + "/snapshot-" + std::to_string(::getpid()) + "-" +
                          std::to_string(MonotonicNowNs());
  std::error_code ec;
  fs::create_directories(dir, ec);
  Status st = ec ? Status(MakeError(dir + ": " + ec.message()))
                 : imageio::WriteImage(dir + "/snapshot.png", pic.image);
  if (!st.ok()) {
    fs::remove_all(dir, ec);
    c.Send("error: snapshot: " + st.error().message + "\n");
    return;
  }
  if (!c.Send("focus: " + pic.focus_line + "\n") || !capture::SendFolder(c.fd(), dir).ok())
    spdlog::warn("snapshot of {}: the client went away", camera);
  fs::remove_all(dir, ec);
}

}  // namespace mct::daemon
