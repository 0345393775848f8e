#include "texel_path.hpp"

#include <algorithm>
#include <cstdlib>

#include "parallel.hpp"

namespace suture {

namespace {

// Whether segments p-q and a-b cross at a point inside both; the expressions of nonshared._proper.
bool proper(double px, double py, double qx, double qy, const double *s) {
  double ax = s[0], ay = s[1], bx = s[2], by = s[3];
  double d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax);
  double d2 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax);
  if (d1 * d2 >= 0) return false;
  double d3 = (qx - px) * (ay - py) - (qy - py) * (ax - px);
  double d4 = (qx - px) * (by - py) - (qy - py) * (bx - px);
  return d3 * d4 < 0;
}

}  // namespace

std::vector<int64_t> texel_path(int64_t start, int64_t goal, const int64_t *allowed, size_t n_allowed,
                                const double *line, size_t n_line, int64_t w, bool diagonal) {
  if (start == goal) return {start};
  if (w < 1) return {};
  std::vector<int64_t> node(allowed, allowed + n_allowed);
  std::sort(node.begin(), node.end());
  node.erase(std::unique(node.begin(), node.end()), node.end());
  auto find = [&](int64_t t) -> ptrdiff_t {
    auto it = std::lower_bound(node.begin(), node.end(), t);
    return it != node.end() && *it == t ? it - node.begin() : -1;
  };
  const int64_t none = -2;
  std::vector<int64_t> prev(node.size(), none);  // parent texel; -1: the start
  ptrdiff_t s = find(start);
  if (s >= 0) prev[size_t(s)] = -1;
  const int64_t steps[8] = {-1, 1, -w, w, -w - 1, -w + 1, w - 1, w + 1};
  int n_steps = diagonal ? 8 : 4;
  std::vector<int64_t> todo{start};
  for (size_t head = 0; head < todo.size(); ++head) {
    int64_t t = todo[head];
    double px = double(t % w) + 0.5, py = double(t / w) + 0.5;
    for (int d = 0; d < n_steps; ++d) {
      int64_t n = t + steps[d];
      ptrdiff_t at = find(n);
      if (at < 0 || prev[size_t(at)] != none || n == start || n < 0 || std::llabs(n % w - t % w) > 1)
        continue;
      double qx = double(n % w) + 0.5, qy = double(n / w) + 0.5;
      bool blocked = false;
      for (size_t k = 0; k + 1 < n_line && !blocked; ++k) blocked = proper(px, py, qx, qy, line + 2 * k);
      if (blocked) continue;
      prev[size_t(at)] = t;
      if (n == goal) {
        std::vector<int64_t> out{n};
        for (int64_t c = n;;) {
          ptrdiff_t i = find(c);
          int64_t p = i >= 0 ? prev[size_t(i)] : -1;
          if (c == start || p < 0) break;
          out.push_back(p);
          c = p;
        }
        std::reverse(out.begin(), out.end());
        return out;
      }
      todo.push_back(n);
    }
  }
  return {};
}

void texel_paths(size_t G, const int64_t *start, const int64_t *goal, const int64_t *allowed,
                 const int64_t *allowed_at, const double *line, const int64_t *line_at, int64_t w,
                 bool diagonal, int threads, std::vector<int64_t> &paths, std::vector<int64_t> &path_at) {
  std::vector<std::vector<int64_t>> found(G);
  parallel_for(G, threads, 64, [&](size_t lo, size_t hi) {
    for (size_t g = lo; g < hi; ++g)
      found[g] =
          texel_path(start[g], goal[g], allowed + allowed_at[g], size_t(allowed_at[g + 1] - allowed_at[g]),
                     line + 2 * line_at[g], size_t(line_at[g + 1] - line_at[g]), w, diagonal);
  });
  path_at.assign(G + 1, 0);
  for (size_t g = 0; g < G; ++g) path_at[g + 1] = path_at[g] + int64_t(found[g].size());
  paths.clear();
  paths.reserve(size_t(path_at[G]));
  for (auto &f : found) paths.insert(paths.end(), f.begin(), f.end());
}

}  // namespace suture
