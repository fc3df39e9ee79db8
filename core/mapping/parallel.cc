// Chunks are taken from a shared counter (whichever thread is free), so only their boundaries are
// fixed; that is enough because a chunk's items write only their own outputs.
#include "core/mapping/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <system_error>
#include <thread>
#include <vector>

namespace mct::mapping {

int ResolveThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

void ForChunks(int n, int chunk, int threads, const std::function<void(int begin, int end)>& body) {
  if (n <= 0) return;
  chunk = std::max(1, chunk);
  const int chunks = (n + chunk - 1) / chunk;
  threads = std::clamp(threads, 1, chunks);
  if (threads == 1) {
    for (int b = 0; b < n; b += chunk) body(b, std::min(n, b + chunk));
    return;
  }
  std::vector<std::exception_ptr> errors(chunks);
  std::atomic<int> next{0};
  const auto work = [&] {
    for (int c = next++; c < chunks; c = next++) {
      try {
        body(c * chunk, std::min(n, (c + 1) * chunk));
      } catch (...) {
        errors[c] = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) {
    try {
      pool.emplace_back(work);
    } catch (const std::system_error&) {  // no thread to be had: the others do its chunks
      break;
    }
  }
  work();
  for (std::thread& t : pool) t.join();
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

void ForEachIndex(int n, int threads, const std::function<void(int i)>& body, int chunk) {
  ForChunks(n, chunk, threads, [&body](int begin, int end) {
    for (int i = begin; i < end; ++i) body(i);
  });
}

}  // namespace mct::mapping
