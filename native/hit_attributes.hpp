// The attributes of first hits, interpolated from their triangles' corners (pipeline/render/trace.py probe).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// out (n, k) double: (1 - u - v) a + u b + v c of triangle tri[i]'s corners a, b, c (corners: (T, 3, k)),
// in numpy's order of trace.probe's bary, ((1 - u) - v) a + u b, then + v c, in doubles.
template <typename T>
void hit_attributes(const T *corners, size_t k, const int64_t *tri, const float *u, const float *v, size_t n,
                    double *out, int threads);

}  // namespace suture
