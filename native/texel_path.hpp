// Shortest texel paths for the non-shared triangulation's gaps (pipeline/seams/nonshared.py).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

// The shortest 4-connected (8-connected with `diagonal`) path start -> goal over texels j * w + i in
// `allowed` (any order, repeats allowed) whose steps between texel centres properly cross no segment of
// the polyline `line` (n_line points x, y in pixels); breadth first, neighbours in the order -1, +1, -w,
// +w (then the diagonals). Empty when there is none.
std::vector<int64_t> texel_path(int64_t start, int64_t goal, const int64_t *allowed, size_t n_allowed,
                                const double *line, size_t n_line, int64_t w, bool diagonal);

// texel_path for G searches at once: search g uses allowed[allowed_at[g] .. allowed_at[g + 1]) and the
// polyline line[line_at[g] .. line_at[g + 1]); the paths are concatenated, path g at
// path_at[g] .. path_at[g + 1]. The offsets must be checked by the caller.
void texel_paths(size_t G, const int64_t *start, const int64_t *goal, const int64_t *allowed,
                 const int64_t *allowed_at, const double *line, const int64_t *line_at, int64_t w,
                 bool diagonal, int threads, std::vector<int64_t> &paths, std::vector<int64_t> &path_at);

}  // namespace suture
