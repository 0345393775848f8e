// A small parallel-for over index ranges on std::thread (the kernels release the GIL first).
#pragma once
#include <algorithm>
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

}  // namespace suture
