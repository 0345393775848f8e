// Ordinary padding of a texture (pipeline/seams/texels.py dilate): rings of empty texels filled with
// the mean of their filled 8-neighbours.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

// In place on img (h x w x c float32, row-major): `rings` times, every texel not yet filled with a
// filled 8-neighbour (neighbours wrap at the image border) takes the mean of the filled ones, in
// double; a texel of an earlier ring is read at its double value, not its stored float32 one, and
// the neighbours are summed in the order (dy, dx) = (-1, -1), (-1, 0), ..., (1, 1) of the
// neighbour at (j - dy, i - dx), so the result is the NumPy reference's to the bit. `filled` (h x w,
// 0 or 1) is the texels filled at the start. Cost: one pass over the mask per ring, plus the ring
// texels.
// With `changed` and `old`, the texels it changed (row-major within each ring, ring by ring) and
// their values before (c per texel) are appended to them, so the caller can put them back.
void dilate_rings(float *img, int h, int w, int c, const uint8_t *filled, int rings,
                  std::vector<int64_t> *changed = nullptr, std::vector<float> *old = nullptr);

}  // namespace suture
