#include "shade.hpp"

#include <cmath>

#include "parallel.hpp"

namespace suture {

namespace {

int64_t wrap(int64_t i, int64_t n, Wrap mode) {
  if (mode == Wrap::clamp) return i < 0 ? 0 : (i > n - 1 ? n - 1 : i);
  if (mode == Wrap::mirror) {
    int64_t period = 2 * n, k = ((i % period) + period) % period;
    return k >= n ? period - 1 - k : k;
  }
  return ((i % n) + n) % n;
}

double max0(double x) { return std::isnan(x) ? x : (x > 0.0 ? x : 0.0); }  // np.maximum(0.0, x)

}  // namespace

namespace {

// value(t): a texel's channel as a double
template <typename T, typename Value>
void bilinear_of(const T *tex, int64_t h, int64_t w, int64_t c, const double *uv, size_t n, Wrap ws, Wrap wt,
                 double *out, int threads, Value value) {
  parallel_for(n, threads, 4096, [=](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i) {
      double x = uv[2 * i] * double(w) - 0.5, y = (1.0 - uv[2 * i + 1]) * double(h) - 0.5;
      double x0 = std::floor(x), y0 = std::floor(y);
      double fx = x - x0, fy = y - y0;
      if (!std::isfinite(x0) || !std::isfinite(y0)) {
        for (int64_t k = 0; k < c; ++k) out[int64_t(i) * c + k] = std::nan("");
        continue;
      }
      int64_t ix = int64_t(x0), iy = int64_t(y0);
      int64_t xa = wrap(ix, w, ws), xb = wrap(ix + 1, w, ws), ya = wrap(iy, h, wt), yb = wrap(iy + 1, h, wt);
      const T *aa = tex + (ya * w + xa) * c, *ab = tex + (ya * w + xb) * c;
      const T *ba = tex + (yb * w + xa) * c, *bb = tex + (yb * w + xb) * c;
      for (int64_t k = 0; k < c; ++k) {
        double top = value(aa[k]) * (1 - fx) + value(ab[k]) * fx;
        double bottom = value(ba[k]) * (1 - fx) + value(bb[k]) * fx;
        out[int64_t(i) * c + k] = top * (1 - fy) + bottom * fy;
      }
    }
  });
}

}  // namespace

template <typename T>
void bilinear(const T *tex, int64_t h, int64_t w, int64_t c, const double *uv, size_t n, Wrap ws, Wrap wt,
              double *out, int threads) {
  bilinear_of(tex, h, w, c, uv, n, ws, wt, out, threads, [](T t) { return double(t); });
}

void bilinear_coded(const uint8_t *tex, const float *table, int64_t h, int64_t w, int64_t c, const double *uv,
                    size_t n, Wrap ws, Wrap wt, double *out, int threads) {
  bilinear_of(tex, h, w, c, uv, n, ws, wt, out, threads, [table](uint8_t t) { return double(table[t]); });
}

template void bilinear<float>(const float *, int64_t, int64_t, int64_t, const double *, size_t, Wrap, Wrap,
                              double *, int);
template void bilinear<double>(const double *, int64_t, int64_t, int64_t, const double *, size_t, Wrap, Wrap,
                               double *, int);

void lambert(size_t m, const int64_t *hit, Field albedo, Field color, Field pos, Field normal, Field ao,
             Field shadow, const double *light, double ambient, double key, float *out, size_t n,
             const float *background, int threads) {
  parallel_for(m, threads, 4096, [=](size_t lo, size_t hi) {
    // the background rows before each hit row (and, in the last range, after the last), when asked for
    auto fill = [=](size_t from, size_t to) {
      for (size_t r = from; background && r < to; ++r)
        for (int c = 0; c < 4; ++c) out[4 * r + size_t(c)] = background[c];
    };
    for (size_t k = lo; k < hi; ++k) {
      size_t r = size_t(hit[k]);
      fill(k == 0 ? 0 : size_t(hit[k - 1]) + 1, r);
      double nx = normal.at(r, 0), ny = normal.at(r, 1), nz = normal.at(r, 2);
      double len = std::sqrt(nx * nx + ny * ny + nz * nz);
      len = std::isnan(len) || len > 1e-30 ? len : 1e-30;  // np.maximum(len, 1e-30)
      nx /= len, ny /= len, nz /= len;
      double lx = light[0] - double(pos.at(r, 0)), ly = light[1] - double(pos.at(r, 1)),
             lz = light[2] - double(pos.at(r, 2));
      double ll = std::sqrt(lx * lx + ly * ly + lz * lz);
      ll = std::isnan(ll) || ll > 1e-30 ? ll : 1e-30;
      lx /= ll, ly /= ll, lz /= ll;
      double ndl = max0(nx * lx + ny * ly + nz * lz);
      double lit = ambient * double(ao.at(r)) + key * ndl * (1.0 - double(shadow.at(r)));
      float *o = out + 4 * r;
      for (int c = 0; c < 3; ++c) o[c] = float(double(albedo.at(k, c) * color.at(r, c)) * lit);
      o[3] = 1.0f;
    }
    if (hi == m && m > 0) fill(size_t(hit[m - 1]) + 1, n);
  });
}

}  // namespace suture
