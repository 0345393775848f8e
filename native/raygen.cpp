#include "raygen.hpp"

#include "parallel.hpp"

namespace suture {

void ao_rays(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
             float *origins, float *dirs, int threads) {
  const std::vector<uint32_t> first = raygen::first_hashes(k, raygen::AO_DIM);
  const uint32_t *h = first.data();
  // by value: the loops keep the pointers in registers across their stores
  parallel_for(n, threads, 256, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      const raygen::Frame frame(normals + 3 * i);
      for (int s = 0; s < k; ++s) {
        size_t o = (i * size_t(k) + size_t(s)) * 3;
        raygen::ao_direction(frame, keys[i], s, h, dirs + o);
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
  const std::vector<uint32_t> first = raygen::first_hashes(k, raygen::LIGHT_DIM);
  const uint32_t *h = first.data();
  parallel_for(n, threads, 256, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      const double *p = points + 3 * i;
      for (int s = 0; s < k; ++s) {
        size_t j = i * size_t(k) + size_t(s), o = j * 3;
        front[j] =
            raygen::light_direction(p, normals + 3 * i, keys[i], s, h, center, radius, dirs + o, tfar[j]);
        origins[o] = float(p[0]);
        origins[o + 1] = float(p[1]);
        origins[o + 2] = float(p[2]);
      }
    }
  });
}

}  // namespace suture
