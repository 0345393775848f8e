// Connected components of an undirected graph (union-find).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// Labels nodes 0..n-1 joined by the edges (a[i], b[i]) (every index already checked < n) by component,
// numbered in the order of each component's smallest node; returns the component count.
int64_t components(size_t n, const int64_t *a, const int64_t *b, size_t edges, int64_t *labels);

}  // namespace suture
