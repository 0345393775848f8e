// Sewing the Seams' sampler (thesis Algorithm 1): bilinear inside charts, barycentric on sewing
// triangles in cells that reach outside a chart (the nearest seam pair's shared triangles, off the seam
// then the other shared triangles of its chart, then the non-shared ones); where no triangle holds a
// point near a seam, the triangles at the seam point nearest it, else the mean of both seam instances'
// bilinear values.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

struct SewingView {
  int w, h;                   // texture size; cells are (h + 1) x (w + 1)
  const int32_t *cell_start;  // (h + 1) * (w + 1)
  const int32_t *cell_count;
  const uint8_t *quadrants;
  const int32_t *entries;     // 2 * triangle + side; 2 * (T + m) for non-shared triangle m
  const double *pos;          // (T, 2, 3, 2) pixel positions per side
  const int64_t *texel;       // (T, 3) flat texel index, bit 31 set for a side-1 (twin) texel
  const int32_t *pair;        // (T,)
  const double *to_twin;      // (E, 2, 2, 3): [pair][side] the pixel-space map to the other instance
  const double *segment;      // (E, 2, 4): [pair][side] ax, ay, bx, by in pixels
  const double *frame;        // (E, 2, 2, 2): [pair][side] tangent vectors of side's chart into the other's
  const int32_t *chart;       // (h, w) chart id of each texel, -1 outside
  const int32_t *pair_chart;  // (E, 2): [pair][side] the chart of that seam instance
  double band;                // pixels: the fallback applies this close to a seam instance
  int64_t T;                  // shared triangles
  // the non-shared triangulation: triangles of weighted vertices (texel, weight, frame) in CSR rows
  const double *ns_pos;     // (M, 3, 2) pixel positions
  const int32_t *ns_tri;    // (M, 3) vertex rows
  const int32_t *ns_start;  // (V + 1) offsets into the entries
  const int64_t *ns_texel;  // flat texel index
  const double *ns_weight;
  const int32_t *ns_frame;  // 2 * pair + side: the tangent frame map into the triangle's chart, -1 none
};

// Where the texture the points are of lies on the table's grid when the grid grows beyond it (for
// charts beyond a clamp-to-edge edge): its w x h texels start at texel (left, top); w = 0: the grid is
// the texture. A point's pixel is x = u w + left, y = (1 - v) h + top.
struct Origin {
  int left = 0, top = 0, w = 0, h = 0;
};

// tex: (h, w, c) float32 rows from the top (the grid's: grown, when origin says so); wrap: 0 repeat, 1 clamp,
// 2 mirror; uv: (n, 2) st (v up). tangent: the texture holds tangent-space vectors (xy in 2 v - 1): values
// fetched across a seam are rotated into the sampled chart's frame. how (n, or null): how each point was
// filtered: 0 bilinear, 1 shared triangles, 2 non-shared, 3 the mean of both instances, 4 bilinear in a
// listed cell (no triangle, farther than band from a seam), 5 the triangles at the nearest point of the
// nearest seam instance (within band of it, no triangle holds the point itself: just off a chart's corner).
void sew_sample(const float *tex, int c, int wrap_s, int wrap_t, const SewingView &s, const double *uv,
                size_t n, float *out, bool tangent, int threads, uint8_t *how = nullptr,
                const Origin &origin = Origin());

}  // namespace suture

namespace suture {

// Cells reached by sewing triangles: for every triangle copy (pos: (T, 2, 3, 2) pixels per side) and
// every cell its bounding box covers whose key cell * n_inst + 2 * pair + side is in `known` (sorted),
// a half-open overlap test (the points a lookup assigns to the cell), then the cell's quadrant bits.
// Appends (cell, bits, entry).
void sew_cells(const double *pos, const int32_t *pair, size_t T, int w, int h, const int64_t *known,
               size_t n_known, int64_t n_inst, std::vector<int64_t> &cells, std::vector<uint8_t> &bits,
               std::vector<int32_t> &entries);

// The cells that list seam instance k (rows of seg: ax, ay, bx, by in pixels; third: its face's corner
// off the edge): within `band` + 0.75 of the segment's points and reaching its face's side of the seam
// line, except cells where plain bilinear is exact: their four texels lie in one chart (chart: (h, w),
// -1 outside) and no seam instance meets the cell's square. Appends (cell, k); cells are
// indexed (j + 1) * (w + 1) + i + 1 for j, i in -1 .. h - 1, -1 .. w - 1.
void seam_cells(const double *seg, const double *third, size_t n, const int32_t *chart, int w, int h,
                double band, std::vector<int64_t> &cells, std::vector<int32_t> &inst);

// The cells' lists from rows (cell[k], bits[k], entry[k]) in any order (every cell in 0 .. n_cells):
// count[c] rows name cell c, its entries are sorted[start[c] .. start[c] + count[c]) (start 0 for an
// empty cell), grouped by cell in cell order and ascending within one, and quadrants[c] is the OR of
// its rows' bits. A counting sort into the caller's arrays (n_cells each, n sorted): no per-row keys
// or permutation.
void cell_lists(const int32_t *cell, const uint8_t *bits, const int32_t *entry, size_t n, size_t n_cells,
                int32_t *start, int32_t *count, uint8_t *quadrants, int32_t *sorted);

}  // namespace suture
