// Frame-set assembly with a fake clock: complete sets, a missing camera (deadline), a late
// camera (discarded), trigger-time tolerance, in-order emission, the pending-set bound, and the
// recycling of sets and discarded payloads.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "capture/source/frame_set_assembler.h"

namespace mct::capture {
namespace {

using Assembler = FrameSetAssembler<std::string>;
using Set = AssembledSet<std::string>;
constexpr int64_t kPeriod = 10'000'000;  // 100 Hz
constexpr int64_t kMs = 1'000'000;

FrameSetAssemblerOptions Options(int cameras, int max_pending = 4) {
  FrameSetAssemblerOptions o;
  o.num_cameras = cameras;
  o.frame_period_ns = kPeriod;
  o.tolerance_fraction = 0.25;
  o.deadline_ns = 30 * kMs;
  o.max_pending_sets = max_pending;
  return o;
}

FrameSetItem<std::string> Item(int cam, int64_t t) {
  std::string s = "c";  // appended piecewise: GCC 12 -O3 false -Wrestrict on "c" + to_string()
  s += std::to_string(cam);
  s += '@';
  s += std::to_string(t / kMs);
  return {cam, t, s};
}

TEST(CaptureAssembler, CompleteSetIsEmittedWhenTheLastCameraReports) {
  Assembler a(Options(3));
  std::vector<Set> out;
  a.Add(Item(2, 100 * kMs), 101 * kMs, &out);
  a.Add(Item(0, 100 * kMs + kMs), 102 * kMs, &out);  // 1 ms jitter, within 2.5 ms tolerance
  EXPECT_TRUE(out.empty());
  a.Add(Item(1, 100 * kMs - kMs), 103 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  const Set& s = out[0];
  EXPECT_TRUE(s.complete());
  EXPECT_EQ(s.reason, EmitReason::kComplete);
  EXPECT_EQ(s.trigger_ns, 100 * kMs);  // reference = first item
  EXPECT_EQ(*s.items[0], "c0@101");
  EXPECT_EQ(*s.items[1], "c1@99");
  EXPECT_EQ(*s.items[2], "c2@100");
  EXPECT_EQ(s.camera_trigger_ns[1], 99 * kMs);
  EXPECT_EQ(a.pending(), 0);
  EXPECT_EQ(a.counters().emitted_complete, 1u);
}

TEST(CaptureAssembler, MissingCameraAtTheDeadlineThenLateItemIsDiscarded) {
  Assembler a(Options(3));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 105 * kMs, &out);
  a.Add(Item(1, 100 * kMs), 106 * kMs, &out);
  EXPECT_EQ(a.NextDeadlineNs(), 135 * kMs);
  a.Poll(134 * kMs, &out);
  EXPECT_TRUE(out.empty());
  a.Poll(135 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].complete());
  EXPECT_EQ(out[0].reason, EmitReason::kDeadline);
  EXPECT_EQ(out[0].missing, std::vector<int>{2});
  EXPECT_FALSE(out[0].items[2].has_value());
  EXPECT_EQ(a.counters().emitted_incomplete, 1u);
  // Camera 2's frame of that set turns up late: counted, discarded, nothing pending.
  out.clear();
  a.Add(Item(2, 100 * kMs + 2 * kMs), 140 * kMs, &out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(a.pending(), 0);
  EXPECT_EQ(a.counters().late_items, 1u);
  a.Add(Item(2, 50 * kMs), 141 * kMs, &out);  // even older
  EXPECT_EQ(a.counters().late_items, 2u);
  // The next set is unaffected.
  for (int c = 0; c < 3; ++c) a.Add(Item(c, 110 * kMs), 142 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete());
}

TEST(CaptureAssembler, CompletingANewerSetEmitsOlderIncompleteSetsFirst) {
  Assembler a(Options(2));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 100 * kMs, &out);  // camera 1 skips this frame
  a.Add(Item(0, 110 * kMs), 110 * kMs, &out);
  a.Add(Item(1, 110 * kMs), 111 * kMs, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].trigger_ns, 100 * kMs);
  // Camera 1's newer frame proves its 100 ms frame lost: out before the newer set (in order).
  EXPECT_EQ(out[0].reason, EmitReason::kPassed);
  EXPECT_EQ(out[0].missing, std::vector<int>{1});
  EXPECT_EQ(out[1].trigger_ns, 110 * kMs);
  EXPECT_TRUE(out[1].complete());
}

TEST(CaptureAssembler, ToleranceSeparatesSetsAndIsConfigurable) {
  for (const double fraction : {0.25, 0.4}) {
    FrameSetAssemblerOptions o = Options(2);
    o.tolerance_fraction = fraction;
    Assembler a(o);
    std::vector<Set> out;
    a.Add(Item(0, 100 * kMs), 100 * kMs, &out);
    a.Add(Item(1, 100 * kMs + 3 * kMs), 101 * kMs, &out);  // 0.3 periods off
    if (fraction < 0.3) {
      EXPECT_TRUE(out.empty());
      EXPECT_EQ(a.pending(), 2);  // two distinct sets
    } else {
      ASSERT_EQ(out.size(), 1u);
      EXPECT_TRUE(out[0].complete());
    }
  }
  FrameSetAssemblerOptions bad = Options(2);
  bad.tolerance_fraction = 0.5;  // adjacent sets could overlap
  EXPECT_FALSE(bad.Check());
  bad = Options(0);
  EXPECT_FALSE(bad.Check());
}

TEST(CaptureAssembler, PendingSetsAreBoundedAndEmittedInOrder) {
  Assembler a(Options(3, /*max_pending=*/2));
  std::vector<Set> out;
  for (int i = 0; i < 6; ++i) {  // only camera 0 reports; the others are stuck
    a.Add(Item(0, (100 + 10 * i) * kMs), (100 + 10 * i) * kMs / 10, &out);  // no deadline hit
    EXPECT_LE(a.pending(), 2);
  }
  EXPECT_EQ(a.counters().evicted, 4u);
  ASSERT_EQ(out.size(), 4u);
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].trigger_ns, (100 + 10 * static_cast<int64_t>(i)) * kMs);
    EXPECT_EQ(out[i].reason, EmitReason::kEvicted);
    EXPECT_EQ(out[i].missing, (std::vector<int>{1, 2}));
  }
  // An item older than every pending set while full becomes its own (evicted) set, in order.
  a.Add(Item(1, 135 * kMs), 20 * kMs, &out);
  EXPECT_EQ(a.counters().late_items, 0u);
  ASSERT_EQ(out.size(), 5u);
  EXPECT_EQ(out[4].trigger_ns, 135 * kMs);
  EXPECT_EQ(out[4].missing, (std::vector<int>{0, 2}));
  EXPECT_EQ(a.pending(), 2);
  a.Flush(&out);
  ASSERT_EQ(out.size(), 7u);
  EXPECT_EQ(out[5].trigger_ns, 140 * kMs);
  EXPECT_EQ(out[6].trigger_ns, 150 * kMs);
  EXPECT_EQ(out[6].reason, EmitReason::kFlushed);
  EXPECT_EQ(a.pending(), 0);
}

// A lost frame (or datagram) of a live camera: its next frame proves the old one will not
// come, so the set missing only it goes out then, not at the deadline; a set that still waits
// for a camera which has not moved on keeps waiting.
TEST(CaptureAssembler, SetMissingOnlyPassedCamerasGoesOutBeforeTheDeadline) {
  Assembler a(Options(3));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 101 * kMs, &out);
  a.Add(Item(1, 100 * kMs), 101 * kMs, &out);  // camera 2's 100 ms frame is lost
  a.Add(Item(0, 110 * kMs), 111 * kMs, &out);
  a.Add(Item(1, 110 * kMs), 111 * kMs, &out);
  EXPECT_TRUE(out.empty());                          // camera 2 has not moved on yet
  a.Add(Item(2, 110 * kMs + kMs), 112 * kMs, &out);  // its next frame: 100 passed, 110 complete
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].trigger_ns, 100 * kMs);
  EXPECT_EQ(out[0].reason, EmitReason::kPassed);
  EXPECT_EQ(out[0].missing, std::vector<int>{2});
  EXPECT_EQ(out[1].trigger_ns, 110 * kMs);
  EXPECT_TRUE(out[1].complete());
  EXPECT_EQ(a.counters().emitted_passed, 1u);
  out.clear();
  // Two cameras missing from the 120 ms set: one moving on is not enough.
  a.Add(Item(0, 120 * kMs), 121 * kMs, &out);
  a.Add(Item(1, 130 * kMs), 131 * kMs, &out);  // camera 1 passed 120
  EXPECT_TRUE(out.empty());                    // camera 2 may still deliver 120
  a.Add(Item(2, 120 * kMs), 132 * kMs, &out);  // it does: 120 complete but for passed camera 1
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].trigger_ns, 120 * kMs);
  EXPECT_EQ(out[0].missing, std::vector<int>{1});
  out.clear();
  // A frame within the tolerance (2.5 ms) joins its trigger's set: 130 passed by all three
  // cameras, 140 complete.
  a.Add(Item(0, 140 * kMs), 141 * kMs, &out);
  a.Add(Item(1, 140 * kMs), 141 * kMs, &out);
  EXPECT_TRUE(out.empty());  // 130 still waits for camera 2 (its newest frame is 120)
  a.Add(Item(2, 140 * kMs + 2 * kMs), 142 * kMs, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].trigger_ns, 130 * kMs);
  EXPECT_EQ(out[0].reason, EmitReason::kPassed);
  EXPECT_EQ(out[0].missing, (std::vector<int>{0, 2}));
  EXPECT_EQ(out[1].trigger_ns, 140 * kMs);
  EXPECT_EQ(out[1].reason, EmitReason::kComplete);
  EXPECT_EQ(a.counters().emitted_passed, 3u);
  // An unexpected (gone) camera is not waited for, passed or not.
  out.clear();
  a.SetExpected(2, false, &out);
  a.Add(Item(0, 150 * kMs), 151 * kMs, &out);
  a.Add(Item(0, 160 * kMs), 161 * kMs, &out);  // camera 1 silent: 150 waits
  EXPECT_TRUE(out.empty());
  a.Add(Item(1, 160 * kMs), 162 * kMs, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].reason, EmitReason::kPassed);
  EXPECT_EQ(out[0].missing, (std::vector<int>{1, 2}));
  EXPECT_EQ(out[1].missing, std::vector<int>{2});
  // A set started by a slow camera after the others moved on goes out at once.
  Assembler b(Options(2));
  out.clear();
  b.Add(Item(0, 110 * kMs), 111 * kMs, &out);
  b.Add(Item(1, 100 * kMs), 112 * kMs, &out);  // camera 0's 100 ms frame was lost
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].trigger_ns, 100 * kMs);
  EXPECT_EQ(out[0].reason, EmitReason::kPassed);
  EXPECT_EQ(out[0].missing, std::vector<int>{0});
  b.Add(Item(1, 110 * kMs), 113 * kMs, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(out[1].complete());
  // Camera 1's stamps were 1 s ahead and step back (its node's clock stepped): its newest
  // before the step must not pass the sets it now misses; they wait for it as for any camera.
  Assembler c(Options(2, 8));
  out.clear();
  c.Add(Item(1, 2120 * kMs), 1121 * kMs, &out);  // ahead: a set of its own
  c.Add(Item(0, 1120 * kMs), 1121 * kMs, &out);
  c.Add(Item(1, 1130 * kMs), 1131 * kMs, &out);  // stepped back
  c.Add(Item(0, 1140 * kMs), 1141 * kMs, &out);
  for (const Set& s : out) EXPECT_NE(s.trigger_ns, 1140 * kMs) << "1140 passed camera 1";
  c.Add(Item(1, 1140 * kMs), 1142 * kMs, &out);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.back().trigger_ns, 1140 * kMs);
  EXPECT_TRUE(out.back().complete());
}

// A camera known gone (a detection node not heard) must not make every set wait for the
// deadline: unexpected, the sets complete without it (listed missing); a pending set waiting
// only for it goes out at once; expected again, the sets wait for it again.
TEST(CaptureAssembler, UnexpectedCameraIsNotWaitedFor) {
  Assembler a(Options(3));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 101 * kMs, &out);
  a.Add(Item(1, 100 * kMs), 102 * kMs, &out);
  EXPECT_TRUE(out.empty());  // waits for camera 2
  a.SetExpected(2, false, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].reason, EmitReason::kComplete);
  EXPECT_EQ(out[0].missing, std::vector<int>{2});
  EXPECT_FALSE(a.expected(2));
  out.clear();
  a.Add(Item(1, 110 * kMs), 111 * kMs, &out);
  EXPECT_TRUE(out.empty());
  a.Add(Item(0, 110 * kMs), 112 * kMs, &out);  // long before the deadline (141 ms)
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].trigger_ns, 110 * kMs);
  EXPECT_EQ(out[0].reason, EmitReason::kComplete);
  out.clear();
  // An item of the unexpected camera is still taken (not required, not discarded).
  a.Add(Item(2, 120 * kMs), 121 * kMs, &out);
  a.Add(Item(0, 120 * kMs), 122 * kMs, &out);
  EXPECT_TRUE(out.empty());
  a.Add(Item(1, 120 * kMs), 123 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete());
  out.clear();
  a.SetExpected(2, true, &out);  // back: sets wait for it again
  EXPECT_TRUE(out.empty());
  a.Add(Item(0, 130 * kMs), 131 * kMs, &out);
  a.Add(Item(1, 130 * kMs), 132 * kMs, &out);
  EXPECT_TRUE(out.empty());
  a.Poll(131 * kMs + 30 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].reason, EmitReason::kDeadline);
  EXPECT_EQ(a.counters().emitted_complete, 1u);
  EXPECT_EQ(a.counters().emitted_incomplete, 3u);
  // With no camera expected a set waits for its deadline (nothing to complete it).
  Assembler b(Options(2));
  out.clear();
  b.SetExpected(0, false, &out);
  b.SetExpected(1, false, &out);
  b.Add(Item(0, 100 * kMs), 101 * kMs, &out);
  EXPECT_TRUE(out.empty());
  b.Poll(131 * kMs, &out);
  EXPECT_EQ(out.size(), 1u);
}

TEST(CaptureAssembler, DuplicatesAndInvalidCamerasAreCounted) {
  Assembler a(Options(2));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 100 * kMs, &out);
  a.Add(Item(0, 100 * kMs + kMs), 101 * kMs, &out);  // same camera, same set
  a.Add(Item(5, 100 * kMs), 101 * kMs, &out);
  a.Add(Item(-1, 100 * kMs), 101 * kMs, &out);
  EXPECT_EQ(a.counters().duplicate_items, 1u);
  EXPECT_EQ(a.counters().invalid_items, 2u);
  a.Add(Item(1, 100 * kMs), 102 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(*out[0].items[0], "c0@100");  // the first item wins
}

TEST(CaptureAssembler, SingleCameraSetsAreEmittedAtOnce) {
  Assembler a(Options(1));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 100 * kMs, &out);
  a.Add(Item(0, 110 * kMs), 110 * kMs, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(out[1].complete());
}

// Sets handed back are reused (their vectors' storage with them): a long stream allocates no set
// beyond the spare pool, and each reused set starts clean.
TEST(CaptureAssembler, RecycledSetsAreReusedClean) {
  Assembler a(Options(3));
  std::vector<Set> out;
  out.reserve(5);
  const int* storage = nullptr;
  for (int f = 0; f < 50; ++f) {
    const int64_t t = (100 + 10 * f) * kMs;
    a.Add(Item(0, t), t, &out);
    if (f % 2 == 0) a.Add(Item(2, t), t + kMs, &out);  // camera 1 never, camera 2 every other
    a.Poll(t + 31 * kMs, &out);                        // past the deadline
    ASSERT_EQ(out.size(), 1u) << f;
    EXPECT_EQ(out[0].missing, (f % 2 == 0 ? std::vector<int>{1} : std::vector<int>{1, 2}));
    EXPECT_EQ(out[0].camera_trigger_ns[1], 0);
    EXPECT_EQ(out[0].items[2].has_value(), f % 2 == 0);
    if (f == 0) storage = out[0].missing.data();
    EXPECT_EQ(out[0].missing.data(), storage);  // the same set again
    for (Set& s : out) a.Recycle(std::move(s));
    out.clear();
  }
  EXPECT_EQ(a.counters().sets_allocated, 0u);
}

// A discarded item's payload stays with the caller (to recycle it); a taken one is moved from.
TEST(CaptureAssembler, DiscardedPayloadIsLeftWithTheCaller) {
  Assembler a(Options(2));
  std::vector<Set> out;
  FrameSetItem<std::string> first = Item(0, 100 * kMs);
  a.Add(std::move(first), 100 * kMs, &out);
  EXPECT_TRUE(first.payload.empty());  // taken (moved from)
  FrameSetItem<std::string> dup = Item(0, 100 * kMs);
  a.Add(std::move(dup), 101 * kMs, &out);
  EXPECT_EQ(dup.payload, "c0@100");  // duplicate: discarded, left as it was
  a.Poll(200 * kMs, &out);
  FrameSetItem<std::string> late = Item(1, 100 * kMs);
  a.Add(std::move(late), 201 * kMs, &out);
  EXPECT_EQ(late.payload, "c1@100");  // late
  EXPECT_EQ(a.counters().late_items, 1u);
}

}  // namespace
}  // namespace mct::capture

namespace mct::capture {
namespace {

FrameSetAssemblerOptions NearestOptions(int cameras) {
  FrameSetAssemblerOptions o = Options(cameras);
  o.grouping = FrameSetGrouping::kNearest;
  o.tolerance_fraction = 0.45;  // +-4.5 ms of a 10 ms period
  return o;
}

// Free-running cameras: camera 1 runs 3 ms behind camera 0; each set pairs the nearest frames
// and its mean time lies between them.
TEST(CaptureAssemblerNearest, FreeRunningFramesPairByNearestTime) {
  Assembler a(NearestOptions(2));
  std::vector<Set> out;
  for (int k = 0; k < 5; ++k) {
    a.Add(Item(0, (100 + 10 * k) * kMs), (101 + 10 * k) * kMs, &out);
    a.Add(Item(1, (103 + 10 * k) * kMs), (104 + 10 * k) * kMs, &out);
  }
  ASSERT_EQ(out.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_TRUE(out[k].complete());
    EXPECT_EQ(out[k].camera_trigger_ns[0], (100 + 10 * k) * kMs);
    EXPECT_EQ(out[k].camera_trigger_ns[1], (103 + 10 * k) * kMs);
    EXPECT_EQ(out[k].MeanTimeNs(), (101 + 10 * k) * kMs + kMs / 2);
  }
  EXPECT_EQ(a.counters().replaced_items, 0u);
}

// A camera whose next frame is nearer to a pending set than its previous one replaces it (the
// farther payload comes back to the caller); in trigger grouping the same item is a duplicate
// or starts a set of its own.
TEST(CaptureAssemblerNearest, NearerFrameOfACameraReplacesTheFartherOne) {
  Assembler a(NearestOptions(3));
  std::vector<Set> out;
  a.Add(Item(0, 100 * kMs), 100 * kMs, &out);  // the set at 100 ms
  a.Add(Item(1, 96 * kMs), 100 * kMs, &out);   // 4 ms before: joins it
  auto nearer = Item(1, 101 * kMs);            // 1 ms after: nearer, replaces the 96 ms frame
  a.Add(std::move(nearer), 101 * kMs, &out);
  EXPECT_EQ(nearer.payload, "c1@96");  // handed back for recycling
  EXPECT_EQ(a.counters().replaced_items, 1u);
  auto farther = Item(1, 104 * kMs);  // 4 ms after: farther than 101, starts a set of its own
  a.Add(std::move(farther), 104 * kMs, &out);
  EXPECT_EQ(a.pending(), 2);
  a.Add(Item(2, 99 * kMs), 105 * kMs, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete());
  EXPECT_EQ(*out[0].items[1], "c1@101");
  EXPECT_EQ(out[0].trigger_ns, 100 * kMs);
  EXPECT_EQ(out[0].MeanTimeNs(), 100 * kMs);  // (100 + 101 + 99) / 3
  // Sets stay in time order: the 104 ms set is still pending, nothing older than 100 ms.
  a.Flush(&out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].trigger_ns, 104 * kMs);
}
}  // namespace
}  // namespace mct::capture
