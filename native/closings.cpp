#include "closings.hpp"

#include <cmath>

namespace suture {

namespace {

double cross(double ux, double uy, double vx, double vy) { return ux * vy - uy * vx; }

}  // namespace

void strip_closings(size_t K, const double *pts, const double *axis, const int64_t *rank, const int64_t *segs,
                    const int64_t *seg_at, int64_t *options, int64_t *ranks, int64_t *found) {
  for (size_t q = 0; q < K * 12; ++q) options[q] = -1, ranks[q] = 0;
  for (size_t k = 0; k < K; ++k) {
    const double *a = axis + 4 * k, *b = a + 2;
    double dx = b[0] - a[0], dy = b[1] - a[1];
    for (int end = 0; end < 2; ++end) {
      const int64_t *own = rank + ((size_t(2 * end) + 0) * K + k) * 8;
      const int64_t *twin = rank + ((size_t(2 * end) + 1) * K + k) * 8;
      int64_t n = 0;
      for (int sum = 0; sum < 8 && n < 3; ++sum)
        for (int i = 0; i <= sum && n < 3; ++i) {
          int j = sum - i;
          int64_t p = own[i], q = twin[j];
          if (p < 0 || q < 0) continue;
          const double *P = pts + 2 * p, *Q = pts + 2 * q;
          double rx = Q[0] - P[0], ry = Q[1] - P[1], wx = P[0] - a[0], wy = P[1] - a[1];
          double den = cross(dx, dy, rx, ry);
          bool good = std::abs(den) > 1e-300;
          if (!good) den = 1.0;
          double t = cross(wx, wy, rx, ry) / den, u = cross(wx, wy, dx, dy) / den;
          if (!(good && t > 0 && t < 1 && u > 0 && u < 1)) continue;  // must cross the seam edge
          bool blocked = false;
          for (int64_t s = seg_at[k]; s < seg_at[k + 1] && !blocked; ++s) {
            int64_t s0 = segs[2 * s], s1 = segs[2 * s + 1];
            if (s0 == p || s0 == q || s1 == p || s1 == q) continue;
            const double *A = pts + 2 * s0, *B = pts + 2 * s1;
            blocked = cross(rx, ry, A[0] - P[0], A[1] - P[1]) * cross(rx, ry, B[0] - P[0], B[1] - P[1]) < 0 &&
                      cross(B[0] - A[0], B[1] - A[1], P[0] - A[0], P[1] - A[1]) *
                              cross(B[0] - A[0], B[1] - A[1], Q[0] - A[0], Q[1] - A[1]) <
                          0;
          }
          if (blocked) continue;
          size_t slot = ((k * 2 + size_t(end)) * 3 + size_t(n)) * 2;
          options[slot] = p, options[slot + 1] = q;
          ranks[slot] = i, ranks[slot + 1] = j;
          ++n;
        }
      found[2 * k + size_t(end)] = n;
    }
  }
}

}  // namespace suture
