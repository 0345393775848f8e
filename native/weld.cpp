#include "weld.hpp"

#include <cstring>

namespace suture {
namespace {

template <typename T>
uint64_t hash_row(const T *row, int dim) {
  uint64_t h = 0x9E3779B97F4A7C15ull;
  for (int c = 0; c < dim; ++c) {
    uint64_t bits = 0;
    std::memcpy(&bits, &row[c], sizeof(T));
    h ^= bits + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
  }
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  return h;
}

}  // namespace

// Open addressing with linear probing; rows are compared bitwise after
// folding -0.0 into 0.0, so equal positions weld and NaNs never match others.
template <typename T>
void weld(const T *points, size_t n, int dim, std::vector<int64_t> *first, std::vector<int32_t> *inverse) {
  std::vector<T> rows(points, points + n * size_t(dim));
  for (T &x : rows)
    if (x == T(0)) x = T(0);
  size_t cap = 16;
  while (cap < n * 2) cap <<= 1;
  std::vector<int32_t> table(cap, -1);  // index into first
  first->clear();
  first->reserve(n / 2 + 1);
  inverse->assign(n, 0);
  const size_t bytes = sizeof(T) * size_t(dim);
  for (size_t i = 0; i < n; ++i) {
    const T *row = rows.data() + i * size_t(dim);
    size_t slot = size_t(hash_row(row, dim)) & (cap - 1);
    while (true) {
      int32_t k = table[slot];
      if (k < 0) {
        table[slot] = int32_t(first->size());
        (*inverse)[i] = int32_t(first->size());
        first->push_back(int64_t(i));
        break;
      }
      if (std::memcmp(rows.data() + size_t((*first)[size_t(k)]) * size_t(dim), row, bytes) == 0) {
        (*inverse)[i] = k;
        break;
      }
      slot = (slot + 1) & (cap - 1);
    }
  }
}

template void weld<float>(const float *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);
template void weld<double>(const double *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);

}  // namespace suture
