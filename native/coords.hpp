// Cage coordinates for points inside closed triangle cages: mean value (Ju et al. 2005) and
// Green (Lipman et al. 2008, with the GCTriInt erratum and a cot^2(theta/2) form for small angles).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// weights: (n, nv), each row summing to 1.
void mean_value(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points,
                size_t n, double *weights, int threads);

// phi: (n, nv) vertex coordinates, psi: (n, nf) face-normal coordinates, for outward-oriented faces,
// by Lipman et al.'s GCTriInt.
void green(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points, size_t n,
           double *phi, double *psi, int threads);

// The same Green coordinates from closed-form edge and solid-angle integrals (several times faster).
void green_closed(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points,
                  size_t n, double *phi, double *psi, int threads);

// out[rows[r]] (=|+=) sum_j W[r, j] src[cols[j]] for every row of dense weight blocks (a *Cages binding).
void apply_blocks(const double *weights, const int64_t *cols, const int64_t *rows, const int64_t *table,
                  size_t nb, const double *src, double *out, bool accumulate, int threads);

// out[rows[r]] += W[r, j] vec[p] over the rows of each pick p = (block b, column j of the block): the
// change of a binding's points when single sources move (one cage vertex dragged, Deformed.move).
void add_columns(const double *weights, const int64_t *rows, const int64_t *table, const int64_t *picks,
                 size_t n_picks, const double *vec, double *out);

}  // namespace suture
