#include "divergence.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "parallel.hpp"

namespace suture {
namespace {

inline double plogp(double p) { return p > 0.0 ? p * std::log2(p) : 0.0; }

}  // namespace

void row_entropy(const float *rows, size_t m, size_t k, double *out, int threads) {
  parallel_for(m, threads, 1024, [&](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      const float *r = rows + i * k;
      double h = 0.0;
      for (size_t j = 0; j < k; ++j) h -= plogp(double(r[j]));
      out[i] = h;
    }
  });
}

void js_pairs(const float *rows, const double *ent, const double *w, size_t m, size_t k, const int64_t *a,
              const int64_t *b, size_t n, double *out, int threads) {
  (void)m;
  parallel_for(n, threads, 1024, [&](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      size_t ia = size_t(a[i]), ib = size_t(b[i]);
      double wa = w[ia], wb = w[ib], s = wa + wb;
      double pa = s > 0.0 ? wa / s : 0.5, pb = 1.0 - pa;
      const float *ra = rows + ia * k, *rb = rows + ib * k;
      double h = 0.0;
      for (size_t j = 0; j < k; ++j) h -= plogp(pa * double(ra[j]) + pb * double(rb[j]));
      double js = h - pa * ent[ia] - pb * ent[ib];
      out[i] = std::min(1.0, std::max(0.0, js));
    }
  });
}

}  // namespace suture
