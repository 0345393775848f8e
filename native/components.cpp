#include "components.hpp"

#include <vector>

namespace suture {

int64_t components(size_t n, const int64_t *a, const int64_t *b, size_t edges, int64_t *labels) {
  std::vector<int64_t> parent(n);
  for (size_t i = 0; i < n; ++i) parent[i] = int64_t(i);
  auto find = [&](int64_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];  // path halving
      x = parent[x];
    }
    return x;
  };
  for (size_t e = 0; e < edges; ++e) {
    int64_t ra = find(a[e]), rb = find(b[e]);
    if (ra < rb)
      parent[rb] = ra;  // the smaller node stays the root
    else if (rb < ra)
      parent[ra] = rb;
  }
  int64_t count = 0;
  for (size_t i = 0; i < n; ++i) labels[i] = -1;
  for (size_t i = 0; i < n; ++i) {  // ascending: a component's label comes with its smallest node
    int64_t r = find(int64_t(i));
    if (labels[r] < 0) labels[r] = count++;
    labels[i] = labels[r];
  }
  return count;
}

}  // namespace suture
