// The renderer's per-pixel shading (pipeline/render/trace.py shade, scene.bilinear), natively.
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

enum class Wrap { repeat = 0, clamp = 1, mirror = 2 };

// Bilinear lookups of an (h, w, c) texture at n st points (v up, texel centres at (i + 0.5) / w): out
// (n, c) double, in numpy's arithmetic of scene.bilinear (float64 weights, texels promoted exactly).
template <typename T>
void bilinear(const T *tex, int64_t h, int64_t w, int64_t c, const double *uv, size_t n, Wrap ws, Wrap wt,
              double *out, int threads);
// The same of an 8-bit texture whose codes stand for table[code] (the float32 values of the 256 codes): the
// same result as bilinear of the texture's values, without a float copy of the texture.
void bilinear_coded(const uint8_t *tex, const float *table, int64_t h, int64_t w, int64_t c, const double *uv,
                    size_t n, Wrap ws, Wrap wt, double *out, int threads);

// A strided float32 field of the sample records: element (i, j) at data[i * row + j * col].
struct Field {
  const float *data;
  int64_t row, col;
  float at(size_t i, int j = 0) const { return data[int64_t(i) * row + int64_t(j) * col]; }
};

// out rows hit[0..m): albedo row k x color x (ambient ao + key (n . l) (1 - shadow)), alpha 1, for the
// record rows hit[k]; with a background (RGBA), every other row of the n rows of out is that colour (hit
// ascending), else they are left alone. The expressions of trace.shade.
void lambert(size_t m, const int64_t *hit, Field albedo, Field color, Field pos, Field normal, Field ao,
             Field shadow, const double *light, double ambient, double key, float *out, size_t n,
             const float *background, int threads);

}  // namespace suture
