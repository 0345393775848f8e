// Secondary-ray generation for the renderer: hashed per-pixel samples, AO and area-light rays.
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// For n shading points (origin already offset), k cosine-weighted directions around each unit
// normal: dirs (n*k*3) float32; origins are the points repeated (n*k*3).
void ao_rays(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
             float *origins, float *dirs, int threads);

// Rays from each point to k uniform points on a sphere (center, radius): unit dirs, whether the sample is
// in front of the surface (n . dir > 0), and tfar = the distance, or -1 for a sample behind the surface
// (shadowed without a ray: occluded_rays(..., negative_blocked=True) does not trace it).
void light_rays(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
                const double *center, double radius, float *origins, float *dirs, float *tfar, uint8_t *front,
                int threads);

}  // namespace suture
