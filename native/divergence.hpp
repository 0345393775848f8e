// Jensen-Shannon divergences between rows of a probability matrix (bits).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// JS(Y|a, b) = H(pi_a p_a + pi_b p_b) - pi_a H(p_a) - pi_b H(p_b), pi from the
// weights w. rows: (m, k) float32; ent: (m,) row entropies; w: (m,) weights.
// For each of n pairs (a[i], b[i]) writes out[i]. Indices must be < m.
void js_pairs(const float *rows, const double *ent, const double *w, size_t m, size_t k, const int64_t *a,
              const int64_t *b, size_t n, double *out, int threads);

// Row entropies in bits.
void row_entropy(const float *rows, size_t m, size_t k, double *out, int threads);

}  // namespace suture
