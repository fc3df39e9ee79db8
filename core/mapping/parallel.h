// A loop over independent items split in fixed chunks over worker threads, for the mapper's work
// outside the bundle adjustment (frame poses, resection, re-checks, the certificate's fits).
// Its result must not depend on the number of threads or on their scheduling: each item writes
// only its own output slot, and the caller reduces the slots in index order afterwards (never a
// sum across threads, never a std::vector<bool> written from two threads).
#pragma once

#include <functional>

namespace mct::mapping {

// Threads to use for `requested` (0: one per core, at least 1).
int ResolveThreads(int requested);

// Calls body(begin, end) for the chunks [0, chunk), [chunk, 2 chunk), ... of [0, n), on up to
// `threads` threads (the calling one among them; 1: all on the calling thread, in order). No
// exception leaves a worker thread: the first chunk's (by index) is rethrown here once every
// thread has joined. If a thread cannot be started, the others take its chunks.
void ForChunks(int n, int chunk, int threads, const std::function<void(int begin, int end)>& body);

// ForChunks with body(i) per item. The default chunk keeps the shared counter's traffic small for
// items of ~10-100 us (a frame's pose, one detection's fit); heavy items (a marker's resection
// over all its detections) go one per chunk.
void ForEachIndex(int n, int threads, const std::function<void(int i)>& body, int chunk = 16);

}  // namespace mct::mapping
