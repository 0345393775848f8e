// A small parallel-for over index ranges on std::thread (the kernels release the GIL first).
#pragma once
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace suture {

// Calls fn(lo, hi) on up to `threads` threads over [0, n), giving each at least `grain` items.
template <typename Fn>
void parallel_for(size_t n, int threads, size_t grain, Fn &&fn) {
  threads = std::max(1, std::min<int>(threads, int((n + grain - 1) / grain)));
  if (threads == 1) {
    fn(size_t(0), n);
    return;
  }
  // the calling thread takes the first range: one thread fewer started (a start and a join cost 50-350
  // us in a virtual machine, and a render calls this some 70 times)
  std::vector<std::thread> pool;
  size_t step = (n + size_t(threads) - 1) / size_t(threads);
  for (int t = 1; t < threads; ++t) {
    size_t lo = size_t(t) * step, hi = std::min(n, lo + step);
    if (lo < hi) pool.emplace_back([&fn, lo, hi] { fn(lo, hi); });
  }
  try {
    fn(size_t(0), std::min(n, step));
  } catch (...) {
    for (auto &th : pool) th.join();
    throw;
  }
  for (auto &th : pool) th.join();
}

// Calls fn(lo, hi) on up to `threads` threads over [0, n) in chunks of `chunk` items, each thread taking the
// next chunk when done with its last: for work whose cost varies along the range (rays that stop at their
// first blocker or run on to their end, hits and misses), where fixed halves leave one thread waiting on the
// other. fn must write only its items' outputs (which thread takes a chunk varies from run to run).
template <typename Fn>
void parallel_chunks(size_t n, int threads, size_t chunk, Fn &&fn) {
  chunk = std::max<size_t>(chunk, 1);
  size_t chunks = (n + chunk - 1) / chunk;
  threads = std::max(1, std::min<int>(threads, int(chunks)));
  if (threads == 1) {
    if (n) fn(size_t(0), n);
    return;
  }
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t c; (c = next.fetch_add(1, std::memory_order_relaxed)) < chunks;)
      fn(c * chunk, std::min(n, (c + 1) * chunk));
  };
  parallel_for(size_t(threads), threads, 1, [&](size_t, size_t) { work(); });
}

}  // namespace suture
