// Groups per-camera items (detections of one frame) into frame sets by trigger time. An item
// belongs to a pending set when |t_item - t_set| <= tolerance_fraction * frame_period_ns
// (t_set = trigger time of the set's first item). A set is emitted when every camera reported,
// or at now >= deadline (its first item's arrival + deadline_ns) with the missing cameras
// flagged. Sets are emitted in trigger order: emitting a set first emits every older pending
// set (each camera's items arrive in order, so what an older set lacks will never come).
// Late items (not newer than the last emitted set, beyond the tolerance) and duplicates are
// counted and discarded. At most max_pending_sets are pending; a new set beyond that emits the
// oldest early (counted). The clock is passed in (now_ns) so tests can use a fake clock.
// Storage is recycled: the sets come from a bounded pool of spare sets made at construction
// (max_pending_sets + 2, vectors sized for num_cameras); an emitted set is moved into the
// caller's vector (reserve max_pending_sets + 1 there and it never grows), and the caller hands
// it back with Recycle() when done, so assembling allocates nothing per set. A discarded item's
// payload is left in the caller's item (to recycle it); an accepted one is moved from.
// Grouping: kTrigger (triggered cameras: an item joins the oldest pending set within the
// tolerance; a second item of a camera for that set is a duplicate) or kNearest (free-running
// cameras, unsynchronised: an item joins the pending set whose time is nearest to its own
// within the tolerance; when its camera is already in that set and the new item is nearer, it
// replaces the older item, whose payload is handed back in the caller's item and counted).
// Expected cameras: a set is complete when every *expected* camera reported (at first: all).
// SetExpected(c, false) for a camera known gone (a detection node not heard, docs/scale-out.md)
// keeps the sets from waiting deadline_ns for it; its items are still taken when they come, and
// it is listed in `missing` when absent. SetExpected(c, true) when it is back.
// Passed cameras (kTrigger): an item of camera c of a later trigger (at least one period minus
// the tolerance after a set's) proves that c's item for that older pending set will never come
// (each camera's items arrive in order: one detection thread per camera, one sender per remote
// camera); an older set whose every expected camera reported or passed it goes out at once
// (kPassed, listed missing) instead of at its deadline: a lost frame or datagram costs the set
// one period, not deadline_ns.
// Not thread-safe: one assembler thread feeds it.
#pragma once

#include <algorithm>
#include <cassert>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace mct::capture {

enum class FrameSetGrouping { kTrigger, kNearest };

struct FrameSetAssemblerOptions {
  int num_cameras = 0;
  FrameSetGrouping grouping = FrameSetGrouping::kTrigger;  // set by the daemon from the cameras
  int64_t frame_period_ns = 33'333'333;
  double tolerance_fraction = 0.25;  // of the frame period; < 0.5 so that sets cannot overlap
  int64_t deadline_ns = 50'000'000;  // wait after a set's first item before emitting it
  int max_pending_sets = 4;
  bool Check(std::string* why = nullptr) const {
    auto fail = [&](const std::string& m) {
      if (why) *why = m;
      return false;
    };
    if (num_cameras < 1) return fail("frame set assembler: num_cameras must be >= 1");
    if (frame_period_ns <= 0) return fail("frame set assembler: frame_period_ns must be > 0");
    if (!(tolerance_fraction > 0.0 && tolerance_fraction < 0.5))
      return fail("frame set assembler: tolerance_fraction must be in (0, 0.5)");
    if (deadline_ns < 0) return fail("frame set assembler: deadline_ns must be >= 0");
    if (max_pending_sets < 1) return fail("frame set assembler: max_pending_sets must be >= 1");
    return true;
  }
  int64_t tolerance_ns() const {
    return static_cast<int64_t>(tolerance_fraction * frame_period_ns);
  }
};

template <typename Payload>
struct FrameSetItem {
  int camera_index = 0;
  int64_t trigger_ns = 0;
  Payload payload{};
};

// kPassed: every camera missing from it delivered a newer frame (its frame was lost).
enum class EmitReason { kComplete, kDeadline, kEvicted, kSuperseded, kFlushed, kPassed };

template <typename Payload>
struct AssembledSet {
  int64_t trigger_ns = 0;                     // the set's reference time (first item)
  std::vector<std::optional<Payload>> items;  // per camera; nullopt = missing
  std::vector<int64_t> camera_trigger_ns;     // per camera; 0 when missing
  std::vector<int> missing;                   // camera indices without an item, ascending
  EmitReason reason = EmitReason::kComplete;
  bool complete() const { return missing.empty(); }
  // Mean time of the items present (the set's time for unsynchronised cameras: the smallest
  // total offset to move them by); trigger_ns for an empty set.
  int64_t MeanTimeNs() const {
    int64_t sum = 0;  // offsets from trigger_ns: no overflow for any real skew
    int n = 0;
    for (size_t c = 0; c < items.size(); ++c)
      if (items[c]) {
        sum += camera_trigger_ns[c] - trigger_ns;
        ++n;
      }
    return n > 0 ? trigger_ns + sum / n : trigger_ns;
  }
};

struct AssemblerCounters {
  uint64_t emitted_complete = 0;
  uint64_t emitted_incomplete = 0;  // deadline, superseded, evicted or flushed with gaps
  uint64_t evicted = 0;             // emitted early because max_pending_sets was reached
  uint64_t late_items = 0;          // discarded: older than an emitted set
  uint64_t duplicate_items = 0;     // discarded: camera already in the matching set
  uint64_t replaced_items = 0;      // kNearest: an item replaced by its camera's nearer one
  uint64_t invalid_items = 0;       // discarded: camera index out of range
  uint64_t emitted_passed = 0;      // kPassed: emitted before the deadline (missing ones passed)
  uint64_t sets_allocated = 0;      // no spare set was left (sets not handed back)
};

template <typename Payload>
class FrameSetAssembler {
 public:
  using Item = FrameSetItem<Payload>;
  using Set = AssembledSet<Payload>;

  explicit FrameSetAssembler(const FrameSetAssemblerOptions& options) : options_(options) {
    assert(options_.Check());
    pending_.reserve(options_.max_pending_sets + 1);
    spares_.reserve(options_.max_pending_sets + 2);
    for (int i = 0; i < options_.max_pending_sets + 2; ++i) spares_.push_back(MakeSet());
    expected_.assign(options_.num_cameras, true);
    num_expected_ = options_.num_cameras;
    newest_ns_.assign(options_.num_cameras, std::numeric_limits<int64_t>::min());
  }

  // Whether sets wait for `camera` (see above). Making it unexpected emits the pending sets that
  // are complete without it (in trigger order) into *out. With no camera expected a set waits for
  // its deadline.
  void SetExpected(int camera, bool expected, std::vector<Set>* out) {
    if (camera < 0 || camera >= options_.num_cameras || expected_[camera] == expected) return;
    expected_[camera] = expected;
    num_expected_ += expected ? 1 : -1;
    // Back after a gap: what it delivered before says nothing about the sets to come.
    if (expected) newest_ns_[camera] = std::numeric_limits<int64_t>::min();
    for (Pending& p : pending_)
      if (p.set.items[camera]) p.count_expected += expected ? 1 : -1;
    for (size_t i = pending_.size(); i-- > 0;)
      if (EmitIfReady(i, out)) return;
  }
  bool expected(int camera) const { return expected_[camera]; }

  // Adds an item that arrived at now_ns; appends the sets that became ready to *out. The item's
  // payload is moved from if the item was taken into a set, left as it was if discarded, and
  // holds the replaced item's payload if it replaced one (kNearest): recycle it in every case.
  void Add(Item&& item, int64_t now_ns, std::vector<Set>* out) {
    Poll(now_ns, out);
    if (item.camera_index < 0 || item.camera_index >= options_.num_cameras) {
      ++counters_.invalid_items;
      return;
    }
    const int64_t tol = options_.tolerance_ns();
    size_t pos = 0;  // first pending set not older than the item (beyond tolerance)
    while (pos < pending_.size() && pending_[pos].set.trigger_ns < item.trigger_ns - tol) ++pos;
    if (options_.grouping == FrameSetGrouping::kTrigger) {
      // A camera whose stamps stepped back (its node's clock stepped, a restart) has moved on
      // only as far as its new stamps: the old newest would pass every set it misses.
      // (The comparison is written so that the initial INT64_MIN cannot overflow.)
      int64_t& newest = newest_ns_[item.camera_index];
      newest = item.trigger_ns + 2 * options_.frame_period_ns < newest
                   ? item.trigger_ns
                   : std::max(newest, item.trigger_ns);
      if (pos > 0) pos = EmitPassed(pos, item.camera_index, out);
    }
    if (options_.grouping == FrameSetGrouping::kNearest) {
      if (AddNearest(pos, item, out)) return;
      // Its own set, in time order (it may lie within the tolerance of a set of its camera).
      while (pos < pending_.size() && pending_[pos].set.trigger_ns <= item.trigger_ns) ++pos;
    } else if (pos < pending_.size() &&
               std::llabs(pending_[pos].set.trigger_ns - item.trigger_ns) <= tol) {
      Pending& p = pending_[pos];
      auto& slot = p.set.items[item.camera_index];
      if (slot) {
        ++counters_.duplicate_items;
        return;
      }
      p.set.camera_trigger_ns[item.camera_index] = item.trigger_ns;
      slot = std::move(item.payload);
      Count(p, item.camera_index);
      EmitIfReady(pos, out);
      return;
    }
    if (have_emitted_ && item.trigger_ns <= last_emitted_ns_ + tol) {
      ++counters_.late_items;
      return;
    }
    // Bound reached: the oldest set goes out early. If the new item is itself older than
    // every pending set, its own set is that oldest one.
    const bool evict = static_cast<int>(pending_.size()) == options_.max_pending_sets;
    if (evict && pos > 0) {
      ++counters_.evicted;
      EmitThrough(0, EmitReason::kEvicted, out);
      --pos;  // the pending sets shifted by one
    }
    Pending p;
    p.set = TakeSpare();
    p.deadline_ns = now_ns + options_.deadline_ns;
    p.set.trigger_ns = item.trigger_ns;
    p.set.camera_trigger_ns[item.camera_index] = item.trigger_ns;
    const int camera = item.camera_index;
    p.set.items[camera] = std::move(item.payload);
    Count(p, camera);
    pending_.insert(pending_.begin() + static_cast<std::ptrdiff_t>(pos), std::move(p));
    if (EmitIfReady(pos, out)) {
    } else if (evict && pos == 0) {
      ++counters_.evicted;
      EmitThrough(0, EmitReason::kEvicted, out);
    }
  }

  // Emits the sets whose deadline passed (and every older pending set before them).
  void Poll(int64_t now_ns, std::vector<Set>* out) {
    for (size_t i = pending_.size(); i-- > 0;)
      if (pending_[i].deadline_ns <= now_ns) {
        EmitThrough(i, EmitReason::kDeadline, out);
        return;
      }
  }

  // Hands an emitted set back for reuse (its payloads are destroyed: take out what you want to
  // keep first). Beyond the spare pool's bound the set is freed.
  void Recycle(Set&& set) {
    if (spares_.size() == spares_.capacity()) return;
    for (auto& item : set.items) item.reset();
    std::fill(set.camera_trigger_ns.begin(), set.camera_trigger_ns.end(), 0);
    set.missing.clear();
    set.reason = EmitReason::kComplete;
    spares_.push_back(std::move(set));
  }

  // Emits every pending set (end of stream).
  void Flush(std::vector<Set>* out) {
    if (!pending_.empty()) EmitThrough(pending_.size() - 1, EmitReason::kFlushed, out);
  }

  // Earliest pending deadline (for the caller's wait), or INT64_MAX when nothing is pending.
  int64_t NextDeadlineNs() const {
    int64_t d = std::numeric_limits<int64_t>::max();
    for (const auto& p : pending_) d = std::min(d, p.deadline_ns);
    return d;
  }
  int pending() const { return static_cast<int>(pending_.size()); }
  const AssemblerCounters& counters() const { return counters_; }
  const FrameSetAssemblerOptions& options() const { return options_; }

 private:
  struct Pending {
    Set set;
    int count_expected = 0;  // items of expected cameras
    int64_t deadline_ns = 0;
  };
  void Count(Pending& p, int camera) const {
    if (expected_[camera]) ++p.count_expected;
  }
  bool Complete(const Pending& p) const {
    return num_expected_ > 0 && p.count_expected == num_expected_;
  }
  // Every expected camera is in p or delivered a frame of a later trigger (within the
  // tolerance of p's next trigger or after it): nothing more can come for p.
  bool Passed(const Pending& p) const {
    if (num_expected_ == 0) return false;
    const int64_t next = p.set.trigger_ns + options_.frame_period_ns - options_.tolerance_ns();
    for (int c = 0; c < options_.num_cameras; ++c)
      if (expected_[c] && !p.set.items[c] && newest_ns_[c] < next) return false;
    return true;
  }
  // Emits pending_[i] (and the older ones) if complete, or (kTrigger) passed. True if it did.
  bool EmitIfReady(size_t i, std::vector<Set>* out) {
    if (Complete(pending_[i])) {
      EmitThrough(i, EmitReason::kComplete, out);
      return true;
    }
    if (options_.grouping != FrameSetGrouping::kTrigger || !Passed(pending_[i])) return false;
    ++counters_.emitted_passed;
    EmitThrough(i, EmitReason::kPassed, out);
    return true;
  }
  // kTrigger: camera's newest item is newer than pending_[0..pos-1]. Emits the newest of
  // those that it leaves passed (and the older ones); returns pos shifted by what went out.
  size_t EmitPassed(size_t pos, int camera, std::vector<Set>* out) {
    for (size_t i = pos; i-- > 0;) {
      if (pending_[i].set.items[camera] || !Passed(pending_[i])) continue;
      ++counters_.emitted_passed;
      EmitThrough(i, EmitReason::kPassed, out);
      return pos - (i + 1);
    }
    return pos;
  }

  // kNearest: puts the item into the pending set nearest in time within the tolerance (from
  // pending_[pos] on) whose slot is free or holds a farther item of the camera. False: no set
  // takes it (a new set is started).
  bool AddNearest(size_t pos, Item& item, std::vector<Set>* out) {
    const int64_t tol = options_.tolerance_ns();
    size_t best = pending_.size();
    int64_t best_d = std::numeric_limits<int64_t>::max();
    for (size_t i = pos; i < pending_.size(); ++i) {
      const Set& s = pending_[i].set;
      const int64_t d = std::llabs(s.trigger_ns - item.trigger_ns);
      if (d > tol) break;  // ascending: the later ones are farther still
      const bool taken = s.items[item.camera_index].has_value();
      if (taken && std::llabs(s.camera_trigger_ns[item.camera_index] - s.trigger_ns) <= d)
        continue;  // the camera's item there is at least as near
      if (d < best_d) best = i, best_d = d;
    }
    if (best == pending_.size()) return false;
    Pending& p = pending_[best];
    auto& slot = p.set.items[item.camera_index];
    p.set.camera_trigger_ns[item.camera_index] = item.trigger_ns;
    if (slot) {
      ++counters_.replaced_items;
      std::swap(*slot, item.payload);  // the farther item goes back to the caller
      return true;
    }
    slot = std::move(item.payload);
    Count(p, item.camera_index);
    if (Complete(p)) EmitThrough(best, EmitReason::kComplete, out);
    return true;
  }

  Set MakeSet() const {
    Set s;
    s.items.resize(options_.num_cameras);
    s.camera_trigger_ns.assign(options_.num_cameras, 0);
    s.missing.reserve(options_.num_cameras);
    return s;
  }
  Set TakeSpare() {
    if (spares_.empty()) {
      ++counters_.sets_allocated;
      return MakeSet();
    }
    Set s = std::move(spares_.back());
    spares_.pop_back();
    return s;
  }

  // Emits pending_[0..last] in trigger order; the older ones as kSuperseded unless `reason`
  // is a bulk reason (flush).
  void EmitThrough(size_t last, EmitReason reason, std::vector<Set>* out) {
    assert(last < pending_.size());
    for (size_t i = 0; i <= last; ++i) {
      Set& s = pending_[i].set;
      const bool bulk = reason == EmitReason::kFlushed || reason == EmitReason::kDeadline;
      s.reason = (i == last || bulk) ? reason : EmitReason::kSuperseded;
      for (int c = 0; c < options_.num_cameras; ++c)
        if (!s.items[c]) s.missing.push_back(c);
      if (s.missing.empty())
        ++counters_.emitted_complete;
      else
        ++counters_.emitted_incomplete;
      last_emitted_ns_ = s.trigger_ns;
      have_emitted_ = true;
      out->push_back(std::move(s));
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(last + 1));
  }

  FrameSetAssemblerOptions options_;
  std::vector<Pending> pending_;    // ascending trigger time, at most max_pending_sets (+1 briefly)
  std::vector<Set> spares_;         // recycled sets, at most max_pending_sets + 2
  std::vector<bool> expected_;      // per camera: sets wait for it
  std::vector<int64_t> newest_ns_;  // per camera: the newest trigger of its items (kTrigger)
  int num_expected_ = 0;
  int64_t last_emitted_ns_ = 0;
  bool have_emitted_ = false;
  AssemblerCounters counters_;
};

}  // namespace mct::capture
