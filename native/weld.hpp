// Welding of points by exact position.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

// For n points of dimension dim (row-major), returns the index of the first
// occurrence of each distinct point (in order of first occurrence) and, per
// point, the index of its distinct point. -0.0 and 0.0 are the same position.
template <typename T>
void weld(const T *points, size_t n, int dim, std::vector<int64_t> *first, std::vector<int32_t> *inverse);

}  // namespace suture
