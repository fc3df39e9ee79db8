// Per-camera frame pool: a fixed ring of preallocated image buffers (allocated once by
// Allocate(), at Configure; never per frame) and a bounded FIFO of filled frames towards the
// consumer. Times are CLOCK_MONOTONIC ns; images are Mono8, row-major, `stride` bytes per row.
//
// Ownership rules (one producer thread = the camera backend, one consumer thread = detection):
//  - Buffers belong to the pool. A FrameHandle is a move-only lease of one buffer; destroying
//    (or Reset()ting) it returns the buffer to the free list. Whoever holds the handle may read
//    and write the buffer; nobody else touches it meanwhile.
//  - The producer leases a buffer with Acquire(), fills pixels + metadata, then gives the
//    handle back with Push(); the consumer gets it with Pop*(). Raw pointers returned by
//    FrameHandle (data(), meta()) borrow for as long as that handle lives, no longer.
//  - Every handle must be destroyed before the pool is destroyed or re-Allocate()d (asserted;
//    Allocate() refuses with an Error while handles are out).
//
// Drop policy kDropOldest (live cameras; the camera is never blocked): when the queue is full
// Push() drops the OLDEST queued frame; when no buffer is free Acquire() reclaims the oldest
// queued frame (also counted dropped_oldest); when every buffer is held by the consumer (or
// the producer) Acquire() returns an empty handle and counts no_free_buffer: the new frame is
// dropped. Producer work is O(1) under one mutex, no allocation.
// Drop policy kBlockProducer (offline replay as fast as possible): nothing is ever dropped;
// Acquire() waits for a free buffer and Push() waits for queue room, until Stop().
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/base/result.h"

namespace mct::capture {

enum class PixelFormat { kMono8 };
int BytesPerPixel(PixelFormat format);

struct FrameMetadata {
  std::string camera_id;      // set once at Allocate (no per-frame string work)
  int camera_index = -1;      // index of the camera in the rig
  uint64_t sequence = 0;      // per-source frame counter, 0, 1, ... (gaps = frames lost)
  int64_t trigger_ns = 0;     // trigger / exposure start, CLOCK_MONOTONIC ns
  int64_t arrival_ns = 0;     // host arrival (buffer filled), CLOCK_MONOTONIC ns
  int64_t source_frame = -1;  // sim: scene frame number; replay: recorded frame number
  int width = 0;
  int height = 0;
  int stride = 0;  // bytes per row
  PixelFormat format = PixelFormat::kMono8;
};

enum class DropPolicy { kDropOldest, kBlockProducer };

struct FramePoolOptions {
  int num_buffers = 8;     // total buffers (queue + consumer + producer)
  int queue_capacity = 4;  // max filled frames waiting for the consumer, <= num_buffers
  DropPolicy policy = DropPolicy::kDropOldest;
  bool Check(std::string* why = nullptr) const;
};

struct PoolCounters {
  uint64_t pushed = 0;          // frames the producer queued
  uint64_t delivered = 0;       // frames the consumer popped
  uint64_t dropped_oldest = 0;  // queued frames discarded to make room for newer ones
  uint64_t no_free_buffer = 0;  // Acquire() failures: all buffers held outside the queue
  uint64_t flushed = 0;         // queued frames discarded by Restart()
};

class FramePool;

// Move-only lease of one pool buffer. Empty when default-constructed or moved from.
class FrameHandle {
 public:
  FrameHandle() = default;
  ~FrameHandle() { Reset(); }
  FrameHandle(FrameHandle&& o) noexcept : pool_(o.pool_), index_(o.index_) { o.pool_ = nullptr; }
  FrameHandle& operator=(FrameHandle&& o) noexcept;
  FrameHandle(const FrameHandle&) = delete;
  FrameHandle& operator=(const FrameHandle&) = delete;

  explicit operator bool() const { return pool_ != nullptr; }
  void Reset();  // returns the buffer to the pool now
  uint8_t* data() const;
  size_t size_bytes() const;
  FrameMetadata& meta() const;
  cv::Mat image() const;  // CV_8UC1 header over the buffer (no copy; valid while held)
  int buffer_index() const { return index_; }

 private:
  friend class FramePool;
  FrameHandle(FramePool* pool, int index) : pool_(pool), index_(index) {}
  FramePool* pool_ = nullptr;
  int index_ = -1;
};

class FramePool {
 public:
  FramePool() = default;
  ~FramePool();
  FramePool(const FramePool&) = delete;
  FramePool& operator=(const FramePool&) = delete;

  // Allocates num_buffers buffers of height * stride bytes with metadata templates
  // (camera id/index, size, format). Error while handles are out or on bad options.
  Status Allocate(const FramePoolOptions& options, const FrameMetadata& frame_template);
  bool allocated() const { return !storage_.empty(); }

  // Producer side.
  FrameHandle Acquire();         // see the drop policy; empty handle = drop
  void Push(FrameHandle frame);  // queues a filled frame (handle of this pool)
  // Consumer side. Empty handle: stopped and drained (or timed out).
  FrameHandle Pop();                       // blocks until a frame arrives or Stop()
  FrameHandle PopFor(int64_t timeout_ns);  // at most timeout_ns
  FrameHandle TryPop();

  // Stop wakes every blocked Acquire/Push/Pop. After Stop, Pop still drains queued frames,
  // then returns empty at once; Acquire returns empty; Push releases the frame.
  void Stop();
  // Clears the stop flag and flushes queued frames (counted); consumer-held handles stay valid.
  void Restart();
  bool stopped() const;

  PoolCounters counters() const;
  int queued() const;
  int free_buffers() const;
  int num_buffers() const { return static_cast<int>(meta_.size()); }
  const FramePoolOptions& options() const { return options_; }
  // Start address of buffer i (tests check that addresses are stable).
  const uint8_t* buffer_address(int i) const { return storage_.data() + i * buffer_bytes_; }

 private:
  friend class FrameHandle;
  void Release(int index);  // handle destroyed
  FrameHandle PopLocked(std::unique_lock<std::mutex>& lock);
  void DropOldestLocked();  // requires queued_ > 0

  FramePoolOptions options_;
  size_t buffer_bytes_ = 0;
  std::vector<uint8_t> storage_;     // num_buffers * buffer_bytes_, one allocation
  std::vector<FrameMetadata> meta_;  // per buffer
  mutable std::mutex mu_;
  std::condition_variable frame_ready_;  // consumer waits
  std::condition_variable space_ready_;  // producer waits (kBlockProducer)
  std::vector<int> free_;                // stack of free buffer indices, capacity num_buffers
  std::vector<int> queue_;               // ring of queued indices, capacity queue_capacity
  int head_ = 0;                         // oldest queued element
  int queued_ = 0;
  int outstanding_ = 0;  // handles alive
  bool stopped_ = false;
  PoolCounters counters_;
};

}  // namespace mct::capture
