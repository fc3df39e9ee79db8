// Bounded multi-producer / single-consumer queue between pipeline stages (detection threads ->
// tracker thread), with a return path so that payloads are recycled, not reallocated.
// Forward: a fixed ring allocated once; items are swapped in and out. Push never blocks the
// producer; when the ring is full the OLDEST item is dropped (counted) and swapped back into
// the producer's item, storage and all. Stop() wakes the consumer; after Stop, Pop drains then
// returns false.
// Return: a bounded pool of spare payloads (RecyclePool below). The consumer hands each
// payload back once it is done with it (GiveBack); a producer whose item has no storage takes
// one (TakeSpare). Both swap, so the heap blocks only change hands: nothing is allocated or
// freed per item while the pool neither runs empty nor overflows (both counted).
// Ownership: an item belongs to whoever holds it; the queue and the pool own what is in them.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <utility>
#include <vector>

namespace mct::daemon {

// Bounded free list. Slots [0, free) hold recycled objects, the rest the empty shells that
// Take swapped in. Take when none is free, or after Stop: false, the caller fills its own object
// (it allocates; counted as a miss). Give when full, or after Stop: false, the caller keeps the
// object and destroys it (counted as an overflow).
template <typename T>
class RecyclePool {
 public:
  // All `capacity` objects are made now and given to prepare() (e.g. to reserve their vectors).
  RecyclePool(int capacity, const std::function<void(T&)>& prepare)
      : slots_(capacity), free_(capacity) {
    if (prepare)
      for (T& t : slots_) prepare(t);
  }
  bool Take(T* out) {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopped_ || free_ == 0) {
      ++misses_;
      return false;
    }
    std::swap(*out, slots_[--free_]);
    return true;
  }
  bool Give(T* obj) {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopped_ || free_ == static_cast<int>(slots_.size())) {
      ++overflows_;
      return false;
    }
    std::swap(*obj, slots_[free_++]);
    return true;
  }
  void Stop() {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
  }
  uint64_t misses() const {
    std::lock_guard<std::mutex> lock(mu_);
    return misses_;
  }
  uint64_t overflows() const {
    std::lock_guard<std::mutex> lock(mu_);
    return overflows_;
  }

 private:
  mutable std::mutex mu_;
  std::vector<T> slots_;
  int free_ = 0;
  bool stopped_ = false;
  uint64_t misses_ = 0;
  uint64_t overflows_ = 0;
};

template <typename T>
class BoundedQueue {
 public:
  // spares: size of the return pool (0: none), its objects made now and given to prepare().
  explicit BoundedQueue(int capacity, int spares = 0,
                        const std::function<void(T&)>& prepare = nullptr)
      : ring_(capacity), spares_(spares, prepare) {}

  // The return path (see the file comment): consumer -> pool -> producer.
  bool GiveBack(T* item) { return spares_.Give(item); }
  bool TakeSpare(T* item) { return spares_.Take(item); }
  const RecyclePool<T>& spares() const { return spares_; }

  void Push(T&& item) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopped_) return;
      if (size_ == static_cast<int>(ring_.size())) {  // full: drop the oldest
        head_ = (head_ + 1) % static_cast<int>(ring_.size());
        --size_;
        ++dropped_;
      }
      std::swap(ring_[(head_ + size_) % static_cast<int>(ring_.size())], item);
      ++size_;
      ++pushed_;
    }
    ready_.notify_one();
  }

  // Waits at most timeout_ns; on success swaps the oldest item into *out.
  bool PopFor(T* out, int64_t timeout_ns) {
    std::unique_lock<std::mutex> lock(mu_);
    ready_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                    [&] { return size_ > 0 || stopped_; });
    if (size_ == 0) return false;
    std::swap(*out, ring_[head_]);
    head_ = (head_ + 1) % static_cast<int>(ring_.size());
    --size_;
    return true;
  }

  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopped_ = true;
    }
    spares_.Stop();
    ready_.notify_all();
  }
  int size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return size_;
  }
  uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mu_);
    return dropped_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable ready_;
  std::vector<T> ring_;
  int head_ = 0;
  int size_ = 0;
  bool stopped_ = false;
  uint64_t pushed_ = 0;
  uint64_t dropped_ = 0;
  RecyclePool<T> spares_;
};

}  // namespace mct::daemon
