// Secondary-ray generation for the renderer: hashed per-pixel samples, AO and area-light rays. The samplers
// are inline so that the fused trace loops (EmbreeRays::ao_blocked, light_blocked) make the same rays as
// ao_rays and light_rays, bit for bit, without writing them to memory.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace suture {

namespace raygen {

[[gnu::always_inline]] inline uint32_t mix(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7FEB352Du;
  x ^= x >> 15;
  x *= 0x846CA68Bu;
  x ^= x >> 16;
  return x;
}

// The part of the random number of (pixel, sample, dimension) that does not depend on the pixel.
[[gnu::always_inline]] inline uint32_t sample_hash(uint32_t sample, uint32_t dim) {
  return mix(sample * 0x85EBCA77u + (dim * 0x27D4EB2Fu + 1u));
}

// The renderer's random number for (pixel key, sample, dimension), in [0, 1), from the sample's hash.
[[gnu::always_inline]] inline float uniform(uint32_t pixel, uint32_t hash) {
  uint32_t key = mix(pixel * 0x9E3779B1u ^ hash);
  return float(key >> 8) * (1.0f / float(1 << 24));
}

// The first rejection attempt's two sample hashes (dimensions dim, dim + 1) of samples 0 .. k-1: the
// attempt nearly every sample takes (pi / 4 of them), its hashes made once per call instead of per ray.
inline std::vector<uint32_t> first_hashes(int k, uint32_t dim) {
  std::vector<uint32_t> h(2 * size_t(std::max(k, 0)));
  for (int s = 0; s < k; ++s)
    h[2 * s] = sample_hash(uint32_t(s), dim), h[2 * s + 1] = sample_hash(uint32_t(s), dim + 1);
  return h;
}

constexpr uint32_t AO_DIM = 4, LIGHT_DIM = 70;

// Duff et al. 2017 tangent frame of a unit normal.
struct Frame {
  double tx, ty, tz, bx, by, bz, nx, ny, nz;
  explicit Frame(const float *n) : nx(n[0]), ny(n[1]), nz(n[2]) {
    double sign = nz >= 0 ? 1.0 : -1.0;
    double a = -1.0 / (sign + nz), b = nx * ny * a;
    tx = 1.0 + sign * nx * nx * a, ty = sign * b, tz = -sign * nx;
    bx = b, by = sign + ny * ny * a, bz = -ny;
  }
};

// Sample s of a cosine-weighted (Malley) direction around the frame's normal: a uniform point of the unit
// disk, drawn by rejection (no trigonometry), lifted onto the hemisphere. first: first_hashes(k, AO_DIM).
[[gnu::always_inline]] inline void ao_direction(const Frame &f, uint32_t key, int s, const uint32_t *first,
                                                float *dir) {
  double x = 0.0, y = 0.0;
  for (uint32_t a = 0; a < 32; ++a) {
    uint32_t hx = a ? sample_hash(uint32_t(s), AO_DIM + 2 * a) : first[2 * s];
    uint32_t hy = a ? sample_hash(uint32_t(s), AO_DIM + 1 + 2 * a) : first[2 * s + 1];
    double px = 2.0 * uniform(key, hx) - 1.0;
    double py = 2.0 * uniform(key, hy) - 1.0;
    if (px * px + py * py < 1.0) {
      x = px, y = py;
      break;
    }
  }
  double z = std::sqrt(std::max(0.0, 1.0 - x * x - y * y));
  dir[0] = float(x * f.tx + y * f.bx + z * f.nx);
  dir[1] = float(x * f.ty + y * f.by + z * f.ny);
  dir[2] = float(x * f.tz + y * f.bz + z * f.nz);
}

// Sample s of a ray from p to a uniform point of the sphere (center, radius) (Marsaglia 1972: rejection in
// the unit disk, no trigonometry): its unit direction, whether it leaves in front of the surface (normal n),
// and its length (tfar), -1 behind the surface. first: first_hashes(k, LIGHT_DIM).
[[gnu::always_inline]] inline bool light_direction(const double *p, const float *n, uint32_t key, int s,
                                                   const uint32_t *first, const double *center, double radius,
                                                   float *dir, float &tfar) {
  double sx = 0.0, sy = 0.0, sz = 1.0;
  for (uint32_t a = 0; a < 32; ++a) {
    uint32_t h1 = a ? sample_hash(uint32_t(s), LIGHT_DIM + 2 * a) : first[2 * s];
    uint32_t h2 = a ? sample_hash(uint32_t(s), LIGHT_DIM + 1 + 2 * a) : first[2 * s + 1];
    double x1 = 2.0 * uniform(key, h1) - 1.0;
    double x2 = 2.0 * uniform(key, h2) - 1.0;
    double q = x1 * x1 + x2 * x2;
    if (q < 1.0) {
      double f = 2.0 * std::sqrt(1.0 - q);
      sx = x1 * f, sy = x2 * f, sz = 1.0 - 2.0 * q;
      break;
    }
  }
  double tx = center[0] + radius * sx - p[0];
  double ty = center[1] + radius * sy - p[1];
  double tz = center[2] + radius * sz - p[2];
  double d = std::sqrt(tx * tx + ty * ty + tz * tz);
  double ix = d > 0 ? tx / d : 0.0, iy = d > 0 ? ty / d : 0.0, iz = d > 0 ? tz / d : 1.0;
  dir[0] = float(ix);
  dir[1] = float(iy);
  dir[2] = float(iz);
  bool front = (ix * n[0] + iy * n[1] + iz * n[2]) > 0;
  tfar = front ? float(d) : -1.0f;  // behind the surface: shadowed whatever it hits, not traced
  return front;
}

}  // namespace raygen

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
