// The non-shared triangulation's gaps (pipeline/seams/nonshared.py): the walk along each chart's
// border from one shared triangulation's cap to the next, the gap's texel path back through the chart
// and its polygon, for every gap of an atlas at once.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

// What the gap walk reads, every index and offset checked by the caller. E seam pairs; instance
// 2 * pair + side; an instance end 2 * instance + end.
struct GapInput {
  size_t E = 0;
  const double *seg = nullptr;      // (E, 2, 4) ax ay bx by of each instance in its chart's pixels
  const int64_t *verts = nullptr;   // (E, 2) 3D vertex id of each pair's two ends
  const int32_t *charts = nullptr;  // (E, 2) chart of each instance
  // (2E, 2) per instance end: 0 its shared triangulation does not reach the edge there, 1 the end lies
  // inside it, 2 a cap (tu, pq below), 3 the pair is blocked (left out)
  const int8_t *kind = nullptr;
  const double *tu = nullptr;       // (2E, 2, 2) the cap's t along the edge and u along p-q
  const int64_t *pq = nullptr;      // (2E, 2, 2) the cap's vertex ids p, q (texel | 1 << 31 for twins)
  const int64_t *own_at = nullptr;  // (2E + 1) CSR: each instance's shared triangulation's own texels
  const int64_t *own = nullptr;
  const int64_t *assoc_at = nullptr;  // (2E + 1) CSR: the texels associated with each instance
  const int64_t *assoc = nullptr;
  size_t n_value_v = 0;  // seam vertices with values, sorted ids
  const int64_t *value_v = nullptr;
  const int64_t *value_at = nullptr;  // (n_value_v + 1) CSR into value_texel / value_chart
  const int64_t *value_texel = nullptr;
  const int32_t *value_chart = nullptr;
  const int32_t *chart_img = nullptr;  // (h, w) chart of every texel centre, -1 outside
  int64_t w = 0, h = 0;
};

// The gaps' kept polygons: vertices (x, y in vx; entries per vertex in vlen; texel, weight, frame rows
// in ve), one rec row per polygon (chart, first vertex, vertices, first entry row, rows, ring vertices)
// and its seam pieces (piece_at CSR into pieces: ((pair * 3 + what) << 1) | side, what 0 / 1 the cap at
// that end, 2 the whole edge); `failed` counts the gaps left to the sampler's fallback.
struct GapOutput {
  std::vector<double> vx, ve;
  std::vector<int64_t> vlen, rec, piece_at{0}, pieces;
  int64_t failed = 0;
};

void gap_polygons(const GapInput &in, GapOutput &out);

}  // namespace suture
