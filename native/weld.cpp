#include "weld.hpp"

#include <cstring>
#include <unordered_map>

namespace suture {
namespace {

template <typename T>
struct Key {
  T v[4];
};

template <typename T>
struct KeyHash {
  int dim;
  size_t operator()(const Key<T> &k) const {
    uint64_t h = 1469598103934665603ull;
    for (int i = 0; i < dim; ++i) {
      uint64_t bits = 0;
      std::memcpy(&bits, &k.v[i], sizeof(T));
      h = (h ^ bits) * 1099511628211ull;
      h ^= h >> 29;
    }
    return size_t(h);
  }
};

template <typename T>
struct KeyEq {
  int dim;
  bool operator()(const Key<T> &a, const Key<T> &b) const {
    return std::memcmp(a.v, b.v, sizeof(T) * size_t(dim)) == 0;
  }
};

}  // namespace

template <typename T>
void weld(const T *points, size_t n, int dim, std::vector<int64_t> *first, std::vector<int32_t> *inverse) {
  std::unordered_map<Key<T>, int32_t, KeyHash<T>, KeyEq<T>> seen(n * 2 + 1, KeyHash<T>{dim}, KeyEq<T>{dim});
  first->clear();
  inverse->assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    Key<T> k{};
    for (int c = 0; c < dim; ++c) {
      T x = points[i * size_t(dim) + size_t(c)];
      k.v[c] = x == T(0) ? T(0) : x;  // fold -0.0 into 0.0
    }
    auto it = seen.emplace(k, int32_t(first->size()));
    if (it.second) first->push_back(int64_t(i));
    (*inverse)[i] = it.first->second;
  }
}

template void weld<float>(const float *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);
template void weld<double>(const double *, size_t, int, std::vector<int64_t> *, std::vector<int32_t> *);

}  // namespace suture
