// A small parallel-for over index ranges on std::thread (the kernels release the GIL first).
#pragma once
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace suture {

// Calls fn(lo, hi) on up to `threads` threads over [0, n), giving each at least `grain` items. What fn
// throws on any thread (a bound check's error, bad_alloc) is thrown here once every range is done: an
// exception leaving a std::thread would end the process. A thread that cannot be started leaves its range
// to the calling thread.
template <typename Fn>
void parallel_for(size_t n, int threads, size_t grain, Fn &&fn) {
  threads = std::max(1, std::min<int>(threads, int((n + grain - 1) / grain)));
  if (threads == 1) {
    fn(size_t(0), n);
    return;
  }
  // the calling thread takes the first range: one thread fewer started (a start and a join cost 50-350
  // us in a virtual machine, and a render calls this some 70 times)
  size_t step = (n + size_t(threads) - 1) / size_t(threads);
  std::vector<std::exception_ptr> errors(static_cast<size_t>(threads));
  auto run = [&fn, &errors, step, n](int t) {
    size_t lo = size_t(t) * step, hi = std::min(n, lo + step);
    if (lo >= hi) return;
    try {
      fn(lo, hi);
    } catch (...) {
      errors[size_t(t)] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  int t = 1;
  try {
    pool.reserve(size_t(threads - 1));
    for (; t < threads; ++t) pool.emplace_back(run, t);
  } catch (...) {  // no more threads: the ranges left run here
    for (; t < threads; ++t) run(t);
  }
  run(0);
  for (auto &th : pool) th.join();
  for (auto &e : errors)
    if (e) std::rethrow_exception(e);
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
