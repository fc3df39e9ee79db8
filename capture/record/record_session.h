// The session `mctrack record` writes (docs/formats.md, "Recorded sessions"): layout A
// (SESSION/<k>/calib.xml, SESSION/<k>/<n>.png, SESSION/timestamps.csv) plus cameras.yaml
// (folder k -> camera id), frames.csv (per frame set and camera: sequence, trigger, arrival),
// detections.jsonl (format B; only the sets every camera's detection ran on) and copies of the
// config and its calibration.
// Writing never stalls capture: Push() hands a whole frame set to a bounded queue read by one
// writer thread; when the queue is full the NEW set is dropped whole (counted), so a frame set
// is written whole or not at all. A set counts as written only once its PNGs are complete on
// disk (each checked for its final IEND chunk) and its index lines are appended; a failed set
// (a full disk) is removed again (images deleted, index files cut back to the previous set), the
// writer stops with the reason, and Finish() still commits the session up to its last complete
// set. Everything goes to a staging directory renamed to SESSION at Finish (config/output_set.h).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/source/frame_pool.h"
#include "config/output_set.h"
#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/markers/detection.h"
#include "core/markers/detector.h"

namespace mct::capture {

struct RecordedFrame {
  capture::FrameMetadata meta;
  cv::Mat image;  // owned copy (CV_8UC1)
  std::vector<MarkerObservation> markers;
  bool detected = true;  // false: detection skipped (behind), `markers` is not "none seen"
};

struct RecordedSet {
  int64_t frame = 0;                   // the set's number n (<n>.png); gaps = sets not written
  int64_t t_ns = 0;                    // the set's trigger time, CLOCK_MONOTONIC ns
  std::vector<RecordedFrame> cameras;  // one per camera, folder order
};

struct SessionWriterOptions {
  int queue_sets = 16;  // frame sets waiting for the writer before new ones are dropped
  // Stop before writing a set when the filesystem has less free than this many times the last
  // set's size (a margin so that the index files can always be appended).
  double free_space_margin = 2.0;
  bool Check(std::string* why = nullptr) const;
};

struct SessionHeader {
  DetectionSession detections;   // dictionary, marker sizes, cameras (folder order, real ids)
  std::string config_path;       // copied as SESSION/mctrackd.yaml
  std::string calibration_path;  // copied as SESSION/calibration.yaml
};

// The session's detections header: the cameras (folder order, by id) from the calibration, the
// dictionary, and the marker sizes of the calibration's objects with the most common one as the
// default (or `marker_size` when > 0). Error when no size is known or a camera is not calibrated.
Result<DetectionSession> SessionHeaderFor(const Calibration& calibration,
                                          const std::vector<std::string>& camera_ids,
                                          const std::string& dictionary, double marker_size = 0.0);

struct SessionWriterCounters {
  int64_t sets_written = 0;
  int64_t sets_dropped = 0;     // queue full: the set was not written (whole)
  int64_t bytes_written = 0;    // PNG bytes
  int64_t sets_undetected = 0;  // written, but a camera's detection was skipped: no detections line
  int64_t sets_detected_after = 0;  // of those, detected from their PNGs by Finish(detector)
  int queued = 0;
  double write_seconds = 0.0;  // writer thread busy time
};

class SessionWriter {
 public:
  static Result<std::unique_ptr<SessionWriter>> Begin(const std::string& out, bool overwrite,
                                                      const SessionHeader& header,
                                                      const SessionWriterOptions& options = {});
  ~SessionWriter();
  // Queues a set (moved from if accepted). False: dropped (queue full or the writer stopped).
  // wait: on a full queue wait for room instead (a replay as fast as possible drops nothing).
  bool Push(RecordedSet&& set, bool wait = false);
  // The writer stopped on an error (a full disk): the reason, else "".
  std::string failure() const;
  SessionWriterCounters counters() const;
  // Writes what is queued (unless the writer failed), stops the thread and commits the session
  // (rename into place). Error when nothing could be committed. detector: first the sets whose
  // live detection was skipped (behind) are detected from their PNGs and detections.jsonl is
  // rewritten with every set, in order (a loaded host costs time at the end, not detections).
  Status Finish(const MarkerDetector* detector = nullptr);
  const std::string& staging() const { return out_->staging(); }

 private:
  SessionWriter() = default;
  void Run();
  Status WriteSet(const RecordedSet& set);
  Status AppendIndex(const RecordedSet& set);
  Status DetectSkipped(const MarkerDetector& detector);

  std::unique_ptr<OutputSet> out_;
  SessionWriterOptions options_;
  DetectionSession detections_;
  int fd_timestamps_ = -1, fd_frames_ = -1, fd_detections_ = -1;
  int64_t last_set_bytes_ = 0;
  std::vector<FrameSet> undetected_;  // written sets whose live detection was skipped
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::condition_variable room_;  // the writer took a set
  std::deque<RecordedSet> queue_;
  bool stopping_ = false;
  std::string failure_;
  SessionWriterCounters counters_;
  std::thread thread_;
};

}  // namespace mct::capture
