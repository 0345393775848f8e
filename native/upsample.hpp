// One I-Render pass: an (N, M) I-Buffer level up to (2N-1, 2M-1).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// prev_f: (n*m, width) float32, prev_key: (n*m, 4) int32 (hit, cluster, look, lit). Fills cur_f and
// cur_key for reused (kind 0) and interpolated (kind 1) samples; evaluated ones (kind 2) are zeroed and
// left for the caller (every row is written). Interpolation averages 2 or 4 neighbours whose cluster and lit
// agree, then renormalizes columns [normal, normal + 3); width 0 classifies (keys and kinds only).
void upsample(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t width, size_t normal,
              bool force, float *cur_f, int32_t *cur_key, int8_t *kinds);

}  // namespace suture
