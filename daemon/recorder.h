// The service's side of `mctrack record` and `mctrack snapshot` (docs/daemon.md, "Recording
// through the service"): requests arrive on the control socket's connection threads
// (daemon/control_socket.h); frames come from the running pipeline, never from a second opening
// of the cameras.
// Data path, off the hot path: while a recording or a snapshot wants images, each detection
// thread copies its frame's image into its detections after detecting (WantImage: one atomic
// load per frame otherwise; no copy, no allocation when nothing records). The tracker thread
// hands every assembled frame set to OnSet, which moves the images and copies the markers of a
// complete set into a RecordedSet and pushes it to the session writer's bounded queue
// (capture/record/record_session.h) without waiting: a full queue drops the NEW set whole,
// counted; a set with a camera missing is not written, counted. Writing (PNG) happens on the
// writer's thread, coverage and progress on the connection's thread: the tracker only moves
// matrices and takes one uncontended mutex per set.
// Session: written under the state directory (`sessions/record-*`, $STATE_DIRECTORY) with the
// same writer as standalone `mctrack record`, then sent over the connection
// (capture/record/session_transfer.h) and deleted once the tool says it has it.
// Protocol (after the request line): "info: ..." first, "progress: <coverage line>" about once
// a second, at the end "stopped: REASON", "fault: REASON" (disk full, camera lost: the session
// is still sent, valid up to its last complete set), "summary: ...", the files, then the tool
// sends "received" and gets "ok". The tool may send "stop" (its Ctrl-C) at any time; its
// connection closing ends the recording and deletes the session. "error: ..." ends a request.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "capture/record/record_coverage.h"
#include "capture/record/record_session.h"
#include "capture/source/frame_set_assembler.h"
#include "daemon/control_socket.h"
#include "daemon/pipeline_types.h"

namespace mct::daemon {

struct RecorderOptions {
  std::string sessions_dir;  // "" : `record` is refused (no state directory)
  std::string unavailable;   // not "": `record` is refused with this reason
  std::vector<std::string> camera_ids;
  std::vector<std::pair<int, int>> image_sizes;  // width, height per camera
  capture::SessionHeader header;                 // detections header, config, calibration
  // Per camera, the response its live corners are made with when a recording starts (its
  // header's cameras[].response_gamma; empty: all linear). Null: the header's as it is.
  std::function<std::vector<double>()> response_gamma;
  capture::SessionWriterOptions writer;
  double progress_period_s = 1.0;
  double snapshot_timeout_s = 2.0;
};

// Parsed `record key=value ...` / `snapshot camera=ID`; Parse returns "" or what is wrong.
struct RecordRequest {
  double duration_s = 0.0;  // 0: until covered, "stop", or the service stops
  bool until_covered = false;
  int min_pair_observations = 200;
  std::string Parse(const std::string& args);
};

class Recorder {
 public:
  // camera_error(k): "" while camera k works, else why (a lost camera stops a recording).
  Recorder(RecorderOptions options, std::function<std::string(int)> camera_error);
  ~Recorder();

  // Detection thread of camera k, per frame: copy this frame's image into its detections.
  bool WantImage(int k) const {
    return recording_.load(std::memory_order_relaxed) ||
           snapshot_wanted_[k].load(std::memory_order_relaxed);
  }
  // Tracker thread, every assembled set (before its detections go back to the pool).
  void OnSet(capture::AssembledSet<CameraDetections>& set);
  // A detection node's sender thread (role detect: frames leave one by one, no sets), every
  // frame before it goes back to the pool: serves snapshots only (recording needs sets).
  void OnFrame(CameraDetections& d);
  // A control connection's request (its thread). `record ...` or `snapshot ...`.
  void Handle(const std::string& request, const PeerCredentials& peer, ControlConnection& c);

  int64_t sets_incomplete() const { return sets_incomplete_.load(); }

 private:
  void Record(const RecordRequest& r, const PeerCredentials& peer, ControlConnection& c);
  // Under mu_: camera k's picture for a waiting snapshot, if one is wanted and d has an image.
  void TakeSnapshot(int k, CameraDetections& d, bool copy);
  void Snapshot(const std::string& camera, ControlConnection& c);
  std::string StopReason(const RecordRequest& r, const capture::CoverageSummary& cs,
                         int64_t start_ns, ControlConnection& c, std::string* said_buf, bool* fault,
                         bool* gone);

  RecorderOptions options_;
  std::function<std::string(int)> camera_error_;
  std::atomic<bool> recording_{false};
  std::atomic<bool> busy_{false};  // a `record` request owns the recorder
  std::unique_ptr<std::atomic<bool>[]> snapshot_wanted_;
  std::atomic<int64_t> sets_incomplete_{0};

  std::mutex mu_;  // guards the fields below (tracker thread vs connection thread)
  std::condition_variable snapshot_cv_;
  capture::SessionWriter* writer_ = nullptr;  // while recording
  int64_t next_frame_ = 0;
  std::vector<std::vector<std::vector<MarkerObservation>>> pending_;  // sets for the coverage
  int snapshot_camera_ = -1;
  cv::Mat snapshot_image_;
  std::vector<MarkerObservation> snapshot_markers_;
  std::mutex snapshot_mu_;  // one snapshot at a time
};

}  // namespace mct::daemon
