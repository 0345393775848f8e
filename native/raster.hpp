// Rasterization of triangles in texture space (texel centers at i + 0.5, j + 0.5).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// xy: (n, 3, 2) pixel coordinates, x right and y down. For each texel whose
// center lies in a triangle (ties go to the lower triangle id), writes the
// triangle id into tri (h*w, init -1) and barycentrics into bary (h*w*3;
// nullptr: ids only).
void rasterize(const double *xy, size_t n, int w, int h, int32_t *tri, float *bary);

}  // namespace suture
