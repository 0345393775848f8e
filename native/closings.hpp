// The closings of the shared triangulations' strips (pipeline/seams/strips.py batch_strips): per seam
// pair end, the first own-to-twin segments, nearest that end first, that cross the seam edge and none of
// the pair's chain segments.
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// For K pairs: pts (n, 2) every pair's points; axis (K, 2, 2) each seam edge's ends a, b; rank
// (2 ends, 2 kinds (own, twin), K, 8) the point index of each pair's kept own / twin points by rank
// along the edge from that end, -1 none; segs (m, 2) the chain segments (point indices), pair k's at
// seg_at[k] .. seg_at[k + 1]. Writes up to three closings per pair end, trying (own rank, twin rank)
// with rank sums 0, 1, ... 7 (own rank ascending within a sum): options (K, 2, 3, 2) their (own, twin)
// points, ranks (K, 2, 3, 2) those ranks, found (K, 2) how many. Every index must be checked by the
// caller; options are -1 and ranks 0 where none was found.
void strip_closings(size_t K, const double *pts, const double *axis, const int64_t *rank, const int64_t *segs,
                    const int64_t *seg_at, int64_t *options, int64_t *ranks, int64_t *found);

}  // namespace suture
