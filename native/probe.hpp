// I-Render's and the reference's first step on a sample: its primary hit, the hit's attributes and the lit
// mask, made natively in the order of operations of the numpy code it replaced (trace.py's probe), so the
// records are the same bits.
#pragma once
#include <cstddef>
#include <cstdint>

#include "embree_rays.hpp"

namespace suture {

struct ProbeScene {
  const double *tri;       // (T, 3, 3) corners
  const float *normals;    // (T, 3, 3) unit corner normals
  const double *uv;        // (T, 3, 2)
  const float *colors;     // (T, 3, 3) or nullptr
  const int64_t *cluster;  // (T,)
  const int64_t *look_of;  // (T,)
  double eps;              // the secondary rays' origin offset along the geometric normal
  double light[3];         // the light's centre
};

// Pixels (x[i], y[i]) probed into packed records (Samples.pack's layout): f (n, 16) float32 position,
// shading normal (on the eye's side of the geometric one), offset (the geometric normal facing the eye times
// eps), UV, AO 1, shadow 0, colour (ones without vertex colours); key (n, 4) int32 triangle + 1 (0: a miss),
// cluster (-1), look (0), lit (the light's centre visible and in front of the surface). Returns the light
// rays traced (hits in front of their surface).
size_t probe(const EmbreeRays &es, const EmbreeRays::Pinhole &cam, const int64_t *x, const int64_t *y,
             size_t n, const ProbeScene &sc, int threads, float *f, int32_t *key);

}  // namespace suture
