#include "raygen.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "parallel.hpp"

namespace suture {
namespace {

[[gnu::always_inline]] inline uint32_t mix(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7FEB352Du;
  x ^= x >> 15;
  x *= 0x846CA68Bu;
  x ^= x >> 16;
  return x;
}

// The renderer's random number for (pixel key, sample, dimension), in [0, 1). Forced inline into the ray
// loops: an opaque call per number made the compiler reload every captured pointer after it.
[[gnu::always_inline]] inline float uniform(uint32_t pixel, uint32_t sample, uint32_t dim) {
  uint32_t key = mix(pixel * 0x9E3779B1u ^ mix(sample * 0x85EBCA77u + (dim * 0x27D4EB2Fu + 1u)));
  return float(key >> 8) * (1.0f / float(1 << 24));
}

}  // namespace

void ao_rays(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
             float *origins, float *dirs, int threads) {
  // by value: the loops keep the pointers in registers across their stores
  parallel_for(n, threads, 256, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      double nx = normals[3 * i], ny = normals[3 * i + 1], nz = normals[3 * i + 2];
      double sign = nz >= 0 ? 1.0 : -1.0;  // Duff et al. 2017 tangent frame
      double a = -1.0 / (sign + nz), b = nx * ny * a;
      double tx = 1.0 + sign * nx * nx * a, ty = sign * b, tz = -sign * nx;
      double bx = b, by = sign + ny * ny * a, bz = -ny;
      for (int s = 0; s < k; ++s) {
        // Cosine-weighted (Malley): a uniform point of the unit disk, drawn by rejection (no trigonometry),
        // lifted onto the hemisphere.
        double x = 0.0, y = 0.0;
        for (uint32_t a = 0; a < 32; ++a) {
          double px = 2.0 * uniform(keys[i], uint32_t(s), 4 + 2 * a) - 1.0;
          double py = 2.0 * uniform(keys[i], uint32_t(s), 5 + 2 * a) - 1.0;
          if (px * px + py * py < 1.0) {
            x = px, y = py;
            break;
          }
        }
        double z = std::sqrt(std::max(0.0, 1.0 - x * x - y * y));
        size_t o = (i * size_t(k) + size_t(s)) * 3;
        dirs[o] = float(x * tx + y * bx + z * nx);
        dirs[o + 1] = float(x * ty + y * by + z * ny);
        dirs[o + 2] = float(x * tz + y * bz + z * nz);
        origins[o] = float(points[3 * i]);
        origins[o + 1] = float(points[3 * i + 1]);
        origins[o + 2] = float(points[3 * i + 2]);
      }
    }
  });
}

void light_rays(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
                const double *center, double radius, float *origins, float *dirs, float *tfar, uint8_t *front,
                int threads) {
  parallel_for(n, threads, 256, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      const double *p = points + 3 * i;
      for (int s = 0; s < k; ++s) {
        // A uniform point of the sphere (Marsaglia 1972): rejection in the unit disk, no trigonometry.
        double sx = 0.0, sy = 0.0, sz = 1.0;
        for (uint32_t a = 0; a < 32; ++a) {
          double x1 = 2.0 * uniform(keys[i], uint32_t(s), 70 + 2 * a) - 1.0;
          double x2 = 2.0 * uniform(keys[i], uint32_t(s), 71 + 2 * a) - 1.0;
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
        size_t j = i * size_t(k) + size_t(s), o = j * 3;
        double ix = d > 0 ? tx / d : 0.0, iy = d > 0 ? ty / d : 0.0, iz = d > 0 ? tz / d : 1.0;
        dirs[o] = float(ix);
        dirs[o + 1] = float(iy);
        dirs[o + 2] = float(iz);
        origins[o] = float(p[0]);
        origins[o + 1] = float(p[1]);
        origins[o + 2] = float(p[2]);
        front[j] = (ix * normals[3 * i] + iy * normals[3 * i + 1] + iz * normals[3 * i + 2]) > 0 ? 1 : 0;
        tfar[j] = front[j] ? float(d) : -1.0f;  // behind the surface: shadowed whatever it hits, not traced
      }
    }
  });
}

}  // namespace suture
