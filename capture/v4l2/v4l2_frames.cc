// V4L2 backend, capture thread side: dequeue, sequence and timestamp bookkeeping, conversion
// into the pool, requeue (see v4l2_source.h for what the timestamps mean).
#include <linux/videodev2.h>

#include <cerrno>
#include <cstring>

#include "capture/v4l2/v4l2_buffer_arg.h"
#include "capture/v4l2/v4l2_convert.h"
#include "capture/v4l2/v4l2_source.h"

namespace mct::capture {

V4l2Source::Dequeued V4l2Source::DequeueOne() {
  V4l2BufferArg a(buf_type_, mplane_);
  v4l2_buffer& b = a.b;
  const v4l2_plane* planes = a.planes;
  if (Xioctl(VIDIOC_DQBUF, &b) < 0) {
    if (errno == EAGAIN) return Dequeued::kEmpty;
    const int e = errno;
    reopen_ = true;
    ReportError(options_.device + (e == ENODEV ? ": the device vanished" : ": streaming failed") +
                " (VIDIOC_DQBUF: " + std::strerror(e) + ")");
    return Dequeued::kFault;
  }
  if (b.index >= maps_.size()) {
    ReportError(options_.device + ": VIDIOC_DQBUF returned buffer " + std::to_string(b.index) +
                " of " + std::to_string(maps_.size()));
    return Dequeued::kFault;
  }
  const auto* base = static_cast<const uint8_t*>(maps_[b.index].addr);
  size_t used = mplane_ ? planes[0].bytesused : b.bytesused;
  if (mplane_) {  // the payload starts data_offset bytes into the plane
    const size_t off = std::min<size_t>(planes[0].data_offset, used);
    base += off;
    used -= off;
  }
  used = std::min(used, maps_[b.index].length);
  const int64_t ts_ns = static_cast<int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                        static_cast<int64_t>(b.timestamp.tv_usec) * 1000;
  HandleFrame(base, used, b.sequence, b.flags, ts_ns);
  if (auto st = QueueBuffer(b.index); !st.ok()) {
    reopen_ = true;
    ReportError(options_.device + (errno == ENODEV ? ": the device vanished" : ": requeue failed") +
                " (VIDIOC_QBUF: " + std::strerror(errno) + ")");
    return Dequeued::kFault;
  }
  return Dequeued::kFrame;
}

void V4l2Source::HandleFrame(const uint8_t* data, size_t bytesused, uint32_t sequence,
                             uint32_t flags, int64_t timestamp_ns) {
  CountCaptured();
  // The driver's sequence counts every frame, also those it dropped for lack of a queued
  // buffer: a jump is that many lost frames.
  const FrameSequence::Step step = sequence_.Next(sequence);
  if (step.regression) regressions_.fetch_add(1, std::memory_order_relaxed);
  if (step.lost > 0) {
    gaps_.fetch_add(1, std::memory_order_relaxed);
    const uint64_t total = lost_.fetch_add(step.lost, std::memory_order_relaxed) + step.lost;
    CountLost(step.lost);  // into SourceCounters::frames_lost: status drops, stop summary
    // Named in the log at most once a second (the counters keep the exact figures).
    const int64_t now = MonotonicNowNs();
    if (last_lost_notice_ns_ == 0 || now - last_lost_notice_ns_ >= 1'000'000'000) {
      last_lost_notice_ns_ = now;
      ReportNotice(options_.device + ": " + std::to_string(step.lost) +
                   " frames lost before sequence " + std::to_string(sequence) + " (" +
                   std::to_string(total) + " lost in total)");
    }
  }
  if (flags & V4L2_BUF_FLAG_ERROR) {  // the data may be corrupt: never hand it on
    const bool first = error_bufs_.fetch_add(1, std::memory_order_relaxed) == 0;
    ReportSkippedFrame(first ? options_.device +
                                   ": buffers flagged V4L2_BUF_FLAG_ERROR are "
                                   "skipped (first: sequence " +
                                   std::to_string(sequence) + ")"
                             : std::string());
    return;
  }
  int64_t t = timestamp_ns;
  if ((flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    ts_source_.store((flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE
                         ? V4l2TimestampSource::kStartOfExposure
                         : V4l2TimestampSource::kEndOfFrame,
                     std::memory_order_relaxed);
  } else {  // another clock (maybe CLOCK_REALTIME): not comparable with other cameras
    t = MonotonicNowNs();
    ts_source_.store(V4l2TimestampSource::kHostArrival, std::memory_order_relaxed);
    if (!noted_clock_) {
      noted_clock_ = true;
      ReportNotice(options_.device +
                   ": the driver's timestamps are not CLOCK_MONOTONIC; using the host's "
                   "arrival time");
    }
  }
  if (last_ts_ != 0 && t <= last_ts_) regressions_.fetch_add(1, std::memory_order_relaxed);
  last_ts_ = t;
  FrameHandle h = pool_.Acquire();
  if (!h) return;  // every pool buffer is held: dropped, counted by the pool
  cv::Mat img = h.image();
  std::string why;
  if (!ConvertV4l2ToGrey(options_.format, data, bytesused, bytesperline_, img, &why)) {
    const bool first = bad_.fetch_add(1, std::memory_order_relaxed) == 0;
    ReportSkippedFrame(first ? options_.device + ": sequence " + std::to_string(sequence) +
                                   " skipped: " + why
                             : std::string());
    return;
  }
  FrameMetadata& m = h.meta();
  m.sequence = step.sequence;
  m.trigger_ns = t;
  m.source_frame = sequence;
  Deliver(std::move(h));
}

}  // namespace mct::capture
