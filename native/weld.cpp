#include "weld.hpp"

#include <cstring>
#include <type_traits>

namespace suture {
namespace {

template <typename T>
using Bits = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;

// A coordinate's bits with -0.0 folded into 0.0: rows are equal when these are.
template <typename T>
inline Bits<T> folded(T x) {
  if (x == T(0)) x = T(0);
  Bits<T> bits;
  std::memcpy(&bits, &x, sizeof(T));
  return bits;
}

template <typename T>
inline uint64_t hash_row(const T *row, int dim) {
  uint64_t h = 0x9E3779B97F4A7C15ull;
  for (int c = 0; c < dim; ++c) {
    h ^= uint64_t(folded(row[c])) + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
  }
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ull;
  h ^= h >> 33;
  return h;
}

template <typename T>
inline bool same_row(const T *a, const T *b, int dim) {
  for (int c = 0; c < dim; ++c)
    if (folded(a[c]) != folded(b[c])) return false;
  return true;
}

constexpr size_t kAhead = 16;  // rows whose slot is prefetched ahead of the one probed

}  // namespace

// Open addressing with linear probing over slots that hold a distinct row's index and its
// hash's high bits (a probe compares rows only where those agree); the hashes are computed
// first so each row's slot is prefetched kAhead rows before it is probed (the table is
// larger than the cache on big meshes). Rows compare bitwise after folding -0.0 into 0.0, so
// equal positions weld and NaNs weld only with NaNs of the same bits. The result does not
// depend on the hash: distinct rows in order of first occurrence.
template <typename T>
void weld(const T *points, size_t n, int dim, std::vector<int64_t> *first, std::vector<int32_t> *inverse) {
  std::vector<uint64_t> hashes(n);
  for (size_t i = 0; i < n; ++i) hashes[i] = hash_row(points + i * size_t(dim), dim);
  size_t cap = 16;
  while (cap < n * 2) cap <<= 1;
  const size_t mask = cap - 1;
  std::vector<uint64_t> table(cap, 0);  // 0: empty; else (hash >> 32) << 32 | (distinct + 1)
  first->clear();
  first->reserve(n / 2 + 1);
  inverse->resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (i + kAhead < n) __builtin_prefetch(&table[hashes[i + kAhead] & mask]);
    const uint64_t h = hashes[i];
    const uint64_t tag = h & 0xFFFFFFFF00000000ull;
    const T *row = points + i * size_t(dim);
    size_t slot = size_t(h) & mask;
    while (true) {
      const uint64_t e = table[slot];
      if (e == 0) {
        const size_t k = first->size();
        table[slot] = tag | uint64_t(k + 1);
        (*inverse)[i] = int32_t(k);
        first->push_back(int64_t(i));
        break;
      }
      if ((e & 0xFFFFFFFF00000000ull) == tag) {
        const size_t k = size_t(e & 0xFFFFFFFFull) - 1;
        if (same_row(points + size_t((*first)[k]) * size_t(dim), row, dim)) {
          (*inverse)[i] = int32_t(k);
          break;
        }
      }
      slot = (slot + 1) & mask;
    }
  }
}

template void weld<float>(const float *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);
template void weld<double>(const double *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);

}  // namespace suture
