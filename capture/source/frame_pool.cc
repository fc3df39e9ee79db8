// Frame pool: mutex + two condition variables; every producer-path operation is O(1) (index
// stack for free buffers, fixed ring for the queue) and allocation-free after Allocate().
#include "capture/source/frame_pool.h"

#include <cassert>
#include <chrono>

namespace mct::capture {

int BytesPerPixel(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono8:
      return 1;
  }
  return 1;
}

bool FramePoolOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (num_buffers < 2) return fail("frame pool needs at least 2 buffers");
  if (queue_capacity < 1 || queue_capacity > num_buffers)
    return fail("frame pool queue_capacity must be in [1, num_buffers]");
  return true;
}

// ---------------------------------------------------------------------------------------------
FrameHandle& FrameHandle::operator=(FrameHandle&& o) noexcept {
  if (this != &o) {
    Reset();
    pool_ = o.pool_;
    index_ = o.index_;
    o.pool_ = nullptr;
  }
  return *this;
}

void FrameHandle::Reset() {
  if (pool_ != nullptr) pool_->Release(index_);
  pool_ = nullptr;
}

uint8_t* FrameHandle::data() const {
  assert(pool_);
  return pool_->storage_.data() + index_ * pool_->buffer_bytes_;
}

size_t FrameHandle::size_bytes() const { return pool_ ? pool_->buffer_bytes_ : 0; }

FrameMetadata& FrameHandle::meta() const {
  assert(pool_);
  return pool_->meta_[index_];
}

cv::Mat FrameHandle::image() const {
  const FrameMetadata& m = meta();
  return cv::Mat(m.height, m.width, CV_8UC1, data(), static_cast<size_t>(m.stride));
}

// ---------------------------------------------------------------------------------------------
FramePool::~FramePool() {
  // A handle outliving its pool would write into freed memory.
  assert(outstanding_ == 0 && "FrameHandle outlived its FramePool");
}

Status FramePool::Allocate(const FramePoolOptions& options, const FrameMetadata& frame_template) {
  std::string why;
  if (!options.Check(&why)) return MakeError(why);
  if (frame_template.width <= 0 || frame_template.height <= 0)
    return MakeError("frame pool: image size must be positive");
  std::lock_guard<std::mutex> lock(mu_);
  if (outstanding_ > 0)
    return MakeError("frame pool: " + std::to_string(outstanding_) +
                     " frame handles are still held; release them before reconfiguring");
  FrameMetadata m = frame_template;
  m.stride = m.width * BytesPerPixel(m.format);
  options_ = options;
  buffer_bytes_ = static_cast<size_t>(m.stride) * m.height;
  storage_.assign(buffer_bytes_ * options.num_buffers, 0);
  meta_.assign(options.num_buffers, m);
  free_.clear();
  free_.reserve(options.num_buffers);
  for (int i = options.num_buffers - 1; i >= 0; --i) free_.push_back(i);
  queue_.assign(options.queue_capacity, -1);
  head_ = queued_ = 0;
  stopped_ = false;
  counters_ = PoolCounters{};
  return OkStatus();
}

void FramePool::DropOldestLocked() {
  assert(queued_ > 0);
  free_.push_back(queue_[head_]);
  head_ = (head_ + 1) % options_.queue_capacity;
  --queued_;
  ++counters_.dropped_oldest;
}

FrameHandle FramePool::Acquire() {
  std::unique_lock<std::mutex> lock(mu_);
  if (storage_.empty()) return {};
  if (options_.policy == DropPolicy::kBlockProducer)
    space_ready_.wait(lock, [&] { return stopped_ || !free_.empty(); });
  if (stopped_) return {};
  if (free_.empty()) {
    if (queued_ == 0) {  // every buffer is held by the consumer (or us): drop the new frame
      ++counters_.no_free_buffer;
      return {};
    }
    DropOldestLocked();  // the consumer is behind: the oldest waiting frame is worth least
  }
  const int index = free_.back();
  free_.pop_back();
  ++outstanding_;
  return FrameHandle(this, index);
}

void FramePool::Push(FrameHandle frame) {
  assert(!frame || frame.pool_ == this);
  if (!frame) return;
  std::unique_lock<std::mutex> lock(mu_);
  if (options_.policy == DropPolicy::kBlockProducer)
    space_ready_.wait(lock, [&] { return stopped_ || queued_ < options_.queue_capacity; });
  if (stopped_) {
    lock.unlock();
    return;  // `frame` is released by its destructor
  }
  if (queued_ == options_.queue_capacity) DropOldestLocked();
  queue_[(head_ + queued_) % options_.queue_capacity] = frame.index_;
  ++queued_;
  --outstanding_;
  frame.pool_ = nullptr;  // the queue owns the buffer now
  ++counters_.pushed;
  lock.unlock();
  frame_ready_.notify_one();
}

FrameHandle FramePool::PopLocked(std::unique_lock<std::mutex>& lock) {
  assert(lock.owns_lock());
  (void)lock;
  if (queued_ == 0) return {};
  const int index = queue_[head_];
  head_ = (head_ + 1) % options_.queue_capacity;
  --queued_;
  ++outstanding_;
  ++counters_.delivered;
  if (options_.policy == DropPolicy::kBlockProducer) space_ready_.notify_one();
  return FrameHandle(this, index);
}

FrameHandle FramePool::Pop() {
  std::unique_lock<std::mutex> lock(mu_);
  frame_ready_.wait(lock, [&] { return stopped_ || queued_ > 0; });
  return PopLocked(lock);
}

FrameHandle FramePool::PopFor(int64_t timeout_ns) {
  std::unique_lock<std::mutex> lock(mu_);
  frame_ready_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                        [&] { return stopped_ || queued_ > 0; });
  return PopLocked(lock);
}

FrameHandle FramePool::TryPop() {
  std::unique_lock<std::mutex> lock(mu_);
  return PopLocked(lock);
}

void FramePool::Release(int index) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    assert(outstanding_ > 0);
    free_.push_back(index);
    --outstanding_;
  }
  space_ready_.notify_one();
}

void FramePool::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
  }
  frame_ready_.notify_all();
  space_ready_.notify_all();
}

void FramePool::Restart() {
  std::lock_guard<std::mutex> lock(mu_);
  while (queued_ > 0) {
    free_.push_back(queue_[head_]);
    head_ = (head_ + 1) % options_.queue_capacity;
    --queued_;
    ++counters_.flushed;
  }
  stopped_ = false;
}

bool FramePool::stopped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stopped_;
}

PoolCounters FramePool::counters() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counters_;
}

int FramePool::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queued_;
}

int FramePool::free_buffers() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(free_.size());
}

}  // namespace mct::capture
