// Replay backend: a recorded session in layout A (config/image_folder.h) played back through
// the same CameraSource interface, one ReplaySource per camera folder (camera_index = position
// in the sorted folder list, camera_id "cam<k>").
//
// Timestamps: trigger_ns = the recorded time of the frame (timestamps.csv t_ns; without it,
// (n - n_first) / fps), plus loop * (recorded span + one period) when looping, so trigger times
// keep increasing and agree across cameras. arrival_ns is the host CLOCK_MONOTONIC as usual.
//
// Pacing: kRealTime delivers frame n at host time start + (t(n) - t(first)), all cameras
// sharing one start, with the live drop policy (kDropOldest: a slow consumer loses frames).
// kAsFastAsPossible is for offline processing and NEVER drops: the pool is forced to
// kBlockProducer, the source thread waits for a free buffer and for queue room.
//
// Decoding: by default each source's own thread decodes the next PNG (capture/imageio
// ReadImageGray, which allocates per frame; the copy into the pool buffer does not) before waiting
// for its due time. With preload = true every image is decoded at Configure, bounded by
// max_preload_bytes for the whole session (Configure fails beyond it). At the end of a non-looping
// session a source stops its pool (consumers drain the queue, then Pop returns empty) and
// finished() turns true; its state stays `streaming` until Stop(). An unreadable or mis-sized
// image is skipped: counted in counters().frames_skipped on every pass, named once in
// TakeNotices(); a camera none of whose images can be used enters `error` (nothing to replay).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/source/camera_source.h"
#include "config/image_folder.h"

namespace mct::capture {

enum class ReplayPacing { kRealTime, kAsFastAsPossible };

struct ReplayOptions {
  ReplayPacing pacing = ReplayPacing::kRealTime;
  double fps = 30.0;  // frame rate when the folder has no timestamps.csv
  bool loop = false;
  bool preload = false;
  int64_t max_preload_bytes = int64_t{1} << 30;
  FramePoolOptions pool;  // policy is overridden by the pacing (see above)
  bool Check(std::string* why = nullptr) const;
};

// Recorded timing of the session, shared by its sources.
struct ReplayTimeline {
  std::vector<int64_t> frame_numbers;  // ascending, union over cameras
  std::vector<int64_t> t_ns;           // recorded time per frame_numbers entry
  int64_t loop_span_ns = 0;            // added per loop
};

class ReplaySource final : public CameraSource {
 public:
  // Borrows folder and timeline (owned by the ReplaySession, which outlives its sources).
  ReplaySource(const ImageFolder& folder, const ReplayTimeline& timeline, int camera_position,
               const ReplayOptions& options);
  ~ReplaySource() override;

  // Host time at which recorded time timeline.t_ns[0] is replayed (kRealTime); set by the
  // session before Start so that every camera shares it. 0 = the time of Start().
  void set_start_ns(int64_t host_ns) { requested_start_ns_ = host_ns; }
  int64_t start_ns() const { return start_ns_; }  // of the current / last run
  bool finished() const { return finished_.load(std::memory_order_acquire); }
  int camera_position() const { return position_; }

 protected:
  Status OnConfigure(const SourceConfig& config) override;
  Status OnStart() override;
  void OnStop() override;

 private:
  void Run();
  bool WaitUntil(int64_t host_ns);  // false when stopping
  Status LoadImage(size_t frame_pos, cv::Mat* image) const;
  // LoadImage, or (already known bad / fails now) skip: false, counted, named the first time.
  bool LoadOrSkip(size_t frame_pos, cv::Mat* image);

  const ImageFolder& folder_;
  const ReplayTimeline& timeline_;
  const int position_;
  const ReplayOptions options_;
  std::vector<cv::Mat> preloaded_;  // per timeline frame (empty Mat: camera lacks the frame)
  std::vector<uint8_t> unusable_;   // per timeline frame: its image failed once, skip it
  int64_t requested_start_ns_ = 0;  // consumed by the next Start
  int64_t start_ns_ = 0;
  std::atomic<bool> finished_{false};
  std::mutex mu_;
  std::condition_variable cv_;
  bool quit_ = false;
  std::thread thread_;
};

class ReplaySession {
 public:
  // Reads the folder (ReadImageFolder) and its timing; Error with the reason.
  static Result<std::unique_ptr<ReplaySession>> Open(const std::string& dir,
                                                     const ReplayOptions& options);
  ~ReplaySession();
  ReplaySession(const ReplaySession&) = delete;
  ReplaySession& operator=(const ReplaySession&) = delete;

  Status Configure();  // every camera (and the preload)
  Status Start();      // one common start time, then every camera
  Status Stop();       // every camera that is streaming or in error

  int num_cameras() const { return static_cast<int>(sources_.size()); }
  ReplaySource& camera(int k) { return *sources_[k]; }
  const ImageFolder& folder() const { return folder_; }
  const ReplayTimeline& timeline() const { return timeline_; }
  bool finished() const;  // every camera delivered its last frame (never when looping)

 private:
  ReplaySession() = default;
  ImageFolder folder_;
  ReplayTimeline timeline_;
  ReplayOptions options_;
  std::vector<std::unique_ptr<ReplaySource>> sources_;
};

}  // namespace mct::capture
