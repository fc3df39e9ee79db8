// Test hook MCTRACKD_TEST_TRACE=DIR (bench/set_phases.py, docs/benchmarks.md): where each
// frame's time goes inside a node, one row per frame (detection node: per message sent; fusion
// node: per message received, per frame set), CLOCK_MONOTONIC ns. Rows go into storage
// allocated at the start (no lock, no allocation, no I/O on a frame's path; rows beyond the
// capacity are counted and not kept) and are written to DIR/<node id>.<kind>.csv at the stop.
// Off (no FrameTrace, a null pointer at every call site) unless the variable is set.
// Thread-safe for any number of writers (each row is claimed by an atomic index); Write() after
// the writers stopped.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace mct::daemon {

class FrameTrace {
 public:
  static constexpr int kMaxStamps = 8;
  // `kind` names the rows (a CSV column, e.g. "sent"), `stamps` the stamp columns (at most
  // kMaxStamps), `camera_ids` the camera column's names (daemon camera index -> id).
  FrameTrace(std::string kind, std::vector<std::string> stamps, std::vector<std::string> camera_ids,
             size_t capacity);

  // One row: camera (daemon index; -1: none), seq (frame_seq / frame_set_seq), the stamps in the
  // order given at construction (missing ones 0).
  void Add(int camera, int64_t seq, std::initializer_list<int64_t> stamps) {
    const size_t i = next_.fetch_add(1, std::memory_order_relaxed);
    if (i >= rows_.size()) return;  // full: counted by next_ beyond the capacity
    Row& r = rows_[i];
    r.camera = camera;
    r.seq = seq;
    int k = 0;
    for (const int64_t t : stamps)
      if (k < kMaxStamps) r.t[k++] = t;
    r.done.store(true, std::memory_order_release);
  }
  size_t size() const;     // rows kept
  size_t dropped() const;  // rows beyond the capacity
  // Writes the rows kept as CSV (kind,camera,seq,<stamps>); false with *why on an I/O error.
  bool Write(const std::string& path, std::string* why) const;

  // MCTRACKD_TEST_TRACE's directory, "" when unset.
  static std::string DirFromEnv();

 private:
  struct Row {
    int camera = -1;
    int64_t seq = 0;
    int64_t t[kMaxStamps] = {};
    std::atomic<bool> done{false};
  };
  std::string kind_;
  std::vector<std::string> stamps_, camera_ids_;
  std::vector<Row> rows_;
  std::atomic<size_t> next_{0};
};

}  // namespace mct::daemon
