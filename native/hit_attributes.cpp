#include "hit_attributes.hpp"

#include "parallel.hpp"

namespace suture {

template <typename T>
void hit_attributes(const T *corners, size_t k, const int64_t *tri, const float *u, const float *v, size_t n,
                    double *out, int threads) {
  parallel_for(n, threads, 4096, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      const T *c = corners + size_t(tri[i]) * 3 * k;
      double uu = double(u[i]), vv = double(v[i]), w = (1.0 - uu) - vv;
      for (size_t j = 0; j < k; ++j) {
        // one rounding per operation, as numpy's (no -march here lets the compiler fuse them)
        double s = w * double(c[j]) + uu * double(c[k + j]);
        out[i * k + j] = s + vv * double(c[2 * k + j]);
      }
    }
  });
}

template void hit_attributes<float>(const float *, size_t, const int64_t *, const float *, const float *,
                                    size_t, double *, int);
template void hit_attributes<double>(const double *, size_t, const int64_t *, const float *, const float *,
                                     size_t, double *, int);

}  // namespace suture
