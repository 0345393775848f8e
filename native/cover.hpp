// Whether points lie strictly inside triangles of their own group (the strips' left-out texels).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// covered[q] = 1 when point q (x, y) lies inside one of the triangles corners[t] (3 x (x, y)) for t in
// [lo[q], hi[q]), farther than `eps` (in cross-product units) from each edge's line; the expressions of
// pipeline/seams/strips.py. The caller checks the ranges.
void points_covered(const double *pts, size_t n, const double *corners, const int64_t *lo, const int64_t *hi,
                    double eps, uint8_t *covered);

}  // namespace suture
