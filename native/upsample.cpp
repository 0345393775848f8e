#include "upsample.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "parallel.hpp"

namespace suture {

namespace {

// Whether one of the four texels a bilinear lookup at f's UV reads lies in the sample's cluster's chart.
bool in_chart(const ChartCheck &ck, const int32_t *key, const float *f) {
  int32_t c = key[1], l = key[2];
  if (c < 0 || size_t(c) >= ck.n_clusters || l < 0 || size_t(l) >= ck.n_looks) return true;
  int32_t chart = ck.cluster_chart[c], w = ck.look_w[l], h = ck.look_h[l];
  if (chart < 0 || w <= 0 || h <= 0) return true;
  double x = double(f[ck.uv]) * w - 0.5, y = (1.0 - double(f[ck.uv + 1])) * h - 0.5;
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  int64_t x0 = int64_t(std::floor(x)), y0 = int64_t(std::floor(y));
  const int32_t *map = ck.chart_map + ck.look_off[l];
  // the texels (x0 + dx) mod w, (y0 + dy) mod h: one division each, the neighbour wrapped by a compare
  int64_t xs[2], ys[2];
  xs[0] = (x0 % w + w) % w, ys[0] = (y0 % h + h) % h;
  xs[1] = xs[0] + 1 == w ? 0 : xs[0] + 1, ys[1] = ys[0] + 1 == h ? 0 : ys[0] + 1;
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx)
      if (map[ys[dy] * w + xs[dx]] == chart) return true;
  return false;
}

// Whether the surface between two hit samples a and b may be smooth: shading normals within the crease
// angle and each sample near the other's facet plane (a depth step, a crack's wall or a fold behind a
// silhouette puts the chord steeply across it). The chord is held to the geometric normals, not the
// shading ones: on a coarse mesh with smooth normals the surface is its flat facets, and a chord along
// a facet leaves the shading tangent plane by as much as the normals bend.
// Whether triangle t's UV map predicts the UV difference duv (UV units) for the chord d within max_texels.
bool uv_predicted(const GeomCheck &g, int32_t t, const float *d, const float *duv) {
  if (t < 0 || size_t(t) >= g.n_tris) return true;
  const float *j = g.uv_jacobian + size_t(t) * 8;
  float ex = (duv[0] - (j[0] * d[0] + j[1] * d[1] + j[2] * d[2])) * j[6];
  float ey = (duv[1] - (j[3] * d[0] + j[4] * d[1] + j[5] * d[2])) * j[7];
  return ex * ex + ey * ey <= g.max_texels * g.max_texels;
}

// The lighting a sample's AO and shadow ratio give, as the display shows it (see GeomCheck::max_contrast).
float shown(float ao, float shadow) {
  return std::pow(std::max(0.0f, 0.3f * ao + 0.9f * (1.0f - shadow)), 1.0f / 2.2f);
}

float lighting(const GeomCheck &g, const float *f) { return shown(f[g.ao], f[g.ao + 1]); }

// Whether no crease or depth step lies between hit samples a and b: shading normals within the crease angle
// and the chord within max_slope of each one's facet plane.
bool smooth_geometry(const GeomCheck &g, const float *a, const float *b) {
  const float *na = a + g.normal, *nb = b + g.normal;
  float dn = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2];
  if (!(dn >= g.min_cos)) return false;
  float d[3] = {b[g.pos] - a[g.pos], b[g.pos + 1] - a[g.pos + 1], b[g.pos + 2] - a[g.pos + 2]};
  float len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  const float *fa = a + g.facet, *fb = b + g.facet;
  float ha = fa[0] * d[0] + fa[1] * d[1] + fa[2] * d[2];
  float hb = fb[0] * d[0] + fb[1] * d[1] + fb[2] * d[2];
  float s2 = g.max_slope * g.max_slope * len2;  // |f . d| <= max_slope |f| |d|, squared
  return ha * ha <= s2 * (fa[0] * fa[0] + fa[1] * fa[1] + fa[2] * fa[2]) &&
         hb * hb <= s2 * (fb[0] * fb[0] + fb[1] * fb[1] + fb[2] * fb[2]);
}

// la, lb: the samples' lighting (see lighting), when g.max_contrast >= 0.
bool smooth_between(const GeomCheck &g, const float *a, const float *b, int32_t ta, int32_t tb, float la,
                    float lb) {
  if (g.max_contrast >= 0.0f && !(std::fabs(la - lb) <= g.max_contrast)) return false;
  if (!smooth_geometry(g, a, b)) return false;
  if (g.uv_jacobian == nullptr || ta == tb) return true;  // one triangle: its UVs are linear along it
  float d[3] = {b[g.pos] - a[g.pos], b[g.pos + 1] - a[g.pos + 1], b[g.pos + 2] - a[g.pos + 2]};
  float duv[2] = {b[g.uv] - a[g.uv], b[g.uv + 1] - a[g.uv + 1]};
  return uv_predicted(g, ta, d, duv) && uv_predicted(g, tb, d, duv);
}

// The pass with the row width W known at compile time (W > 0), or the runtime `width` (W == 0), so the
// averaging loops of the usual widths unroll. The arithmetic is the same in every instance.
template <size_t W>
void upsample_rows(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t runtime_width,
                   size_t normal, bool force, float *cur_f, int32_t *cur_key, int8_t *kinds,
                   const ChartCheck &check, const GeomCheck &geom) {
  const size_t width = W ? W : runtime_width;
  const size_t n2 = 2 * n - 1, m2 = 2 * m - 1;
  // each previous sample's lighting once (a sample is a neighbour of up to 8 new ones, in up to 12 pairs)
  std::vector<float> light;
  const bool contrast = geom.on && geom.max_contrast >= 0.0f;
  if (contrast) {  // hits only: the pairs compared are of hits
    light.resize(n * m);
    parallel_for(n * m, 2, 4096, [&](size_t lo, size_t hi) {
      for (size_t i = lo; i < hi; ++i) light[i] = prev_key[i * 4] ? lighting(geom, prev_f + i * width) : 0.0f;
    });
  }
  // rows are independent, so the output is the same whichever of the two threads makes a row: chunks of rows
  // taken in turn (a background row costs a fraction of a row across the object)
  parallel_chunks(m2, 2, 16, [&](size_t lo, size_t hi) {
    for (size_t j = lo; j < hi; ++j) {
      const size_t b = j / 2, b1 = std::min(b + 1, m - 1);
      const bool oy = j % 2 == 1;
      for (size_t i = 0; i < n2; ++i) {
        const size_t out = j * n2 + i, a = i / 2, a1 = std::min(a + 1, n - 1);
        const bool ox = i % 2 == 1;
        size_t q[4] = {b * n + a, 0, 0, 0};
        int count = 1;
        if (ox && oy) {
          q[1] = b * n + a1;
          q[2] = b1 * n + a;
          q[3] = b1 * n + a1;
          count = 4;
        } else if (ox) {
          q[1] = b * n + a1;
          count = 2;
        } else if (oy) {
          q[1] = b1 * n + a;
          count = 2;
        }
        const bool miss = prev_key[q[0] * 4] == 0;
        if (count == 1) {  // reused
          if (!miss) std::memcpy(cur_f + out * width, prev_f + q[0] * width, width * sizeof(float));
          std::memcpy(cur_key + out * 4, prev_key + q[0] * 4, 4 * sizeof(int32_t));
          kinds[out] = 0;
          continue;
        }
        bool same = !force;
        for (int k = 1; k < count && same; ++k)
          same = prev_key[q[k] * 4 + 1] == prev_key[q[0] * 4 + 1] &&
                 prev_key[q[k] * 4 + 3] == prev_key[q[0] * 4 + 3];
        if (same && geom.on && !miss)  // hits: no crease, crack or fold between them
          for (int k = 0; k < count && same; ++k)
            for (int l = k + 1; l < count && same; ++l)
              same = smooth_between(geom, prev_f + q[k] * width, prev_f + q[l] * width,
                                    prev_key[q[k] * 4] - 1, prev_key[q[l] * 4] - 1,
                                    contrast ? light[q[k]] : 0.0f, contrast ? light[q[l]] : 0.0f);
        if (!same) {  // evaluated: the caller fills the row; zeros until then, never stale memory
          kinds[out] = 2;
          std::memset(cur_key + out * 4, 0, 4 * sizeof(int32_t));
          continue;
        }
        kinds[out] = 1;
        std::memcpy(cur_key + out * 4, prev_key + q[0] * 4, 4 * sizeof(int32_t));
        // classification only: keys, no attributes; misses between misses: none to interpolate
        if (width == 0 || miss) continue;
        float *f = cur_f + out * width;
        const float *p0 = prev_f + q[0] * width, *p1 = prev_f + q[1] * width;
        if (count == 2) {
          for (size_t c = 0; c < width; ++c) f[c] = ((0.0f + p0[c]) + p1[c]) / 2.0f;
        } else {
          const float *p2 = prev_f + q[2] * width, *p3 = prev_f + q[3] * width;
          for (size_t c = 0; c < width; ++c) f[c] = ((((0.0f + p0[c]) + p1[c]) + p2[c]) + p3[c]) / 4.0f;
        }
        if (check.n_looks && !in_chart(check, cur_key + out * 4, f)) {  // a UV off its chart: evaluate
          kinds[out] = 2;
          std::memset(f, 0, width * sizeof(float));
          std::memset(cur_key + out * 4, 0, 4 * sizeof(int32_t));
          continue;
        }
        float len =
            std::sqrt(f[normal] * f[normal] + f[normal + 1] * f[normal + 1] + f[normal + 2] * f[normal + 2]);
        if (len > 0)
          for (size_t c = normal; c < normal + 3; ++c) f[c] /= len;
      }
    }
  });
}

}  // namespace

void lighting_between(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t width,
                      const int64_t *samples, size_t count, const float *sample_f, size_t sample_width,
                      const int32_t *sample_key, const int64_t *region, size_t n_regions,
                      size_t min_neighbours, const GeomCheck &geom, uint8_t *ok, float *ratios,
                      size_t min_shadow) {
  if (!min_shadow) min_shadow = min_neighbours;
  const size_t n2 = 2 * n - 1;
  for (size_t s = 0; s < count; ++s) {
    const size_t i = size_t(samples[s]) % n2, j = size_t(samples[s]) / n2;
    const size_t a = i / 2, b = j / 2;
    const size_t a1 = i % 2 ? std::min(a + 1, n - 1) : a, b1 = j % 2 ? std::min(b + 1, m - 1) : b;
    size_t q[4] = {b * n + a, b * n + a1, b1 * n + a, b1 * n + a1};
    const float *fs = sample_f + s * sample_width;
    const int32_t *ks = sample_key + s * 4;
    auto region_of = [&](int32_t c) { return c >= 0 && size_t(c) < n_regions ? region[c] : int64_t(-1); };
    const int64_t rs = region ? region_of(ks[1]) : 0;
    // the lit ones (lit as the sample: both terms, 5.3.1) and every one (the AO term alone)
    const float *lit[4], *any[4];
    size_t n_lit = 0, n_any = 0, n_unlike = 0;  // n_unlike: hit neighbours lit otherwise, wherever they lie
    for (int k = 0; k < 4; ++k) {
      bool repeat = false;  // a 2-neighbour sample names each neighbour twice
      for (int l = 0; l < k; ++l) repeat |= q[l] == q[k];
      if (repeat || ks[0] == 0) continue;
      const int32_t *kq = prev_key + q[k] * 4;
      const float *fq = prev_f + q[k] * width;
      if (kq[0] == 0) continue;  // hit
      n_unlike += kq[3] != ks[3];
      if (region && region_of(kq[1]) != rs) continue;
      if (!smooth_geometry(geom, fs, fq)) continue;
      any[n_any++] = fq;
      if (kq[3] == ks[3]) lit[n_lit++] = fq;
    }
    // the spread of the display's lighting over neighbours as one term varies, the other held at ref
    auto spread = [&](const float *const *set, size_t count_, int term, float ref) {
      float lo = INFINITY, hi = -INFINITY;
      for (size_t k = 0; k < count_; ++k) {
        float v = set[k][geom.ao + term];
        float L = term == 0 ? shown(v, ref) : shown(ref, v);
        lo = std::min(lo, L), hi = std::max(hi, L);
      }
      return hi - lo;
    };
    auto mean = [&](const float *const *set, size_t count_, int term) {
      double sum = 0.0;
      for (size_t k = 0; k < count_; ++k) sum += set[k][geom.ao + term];
      return count_ ? float(sum / double(count_)) : 0.0f;
    };
    // fewer than min_neighbours (min_shadow): shadow ratios of 0 or 1 only (full light or an umbra, no
    // penumbra), and no shadow boundary at hand (a hit neighbour lit otherwise, wherever it lies)
    auto whole = [&](const float *const *set, size_t count_) {
      for (size_t k = 0; k < count_; ++k)
        if (set[k][geom.ao + 1] != 0.0f && set[k][geom.ao + 1] != 1.0f) return false;
      return true;
    };
    float lo = INFINITY, hi = -INFINITY;
    for (size_t k = 0; k < n_lit; ++k) {
      float L = lighting(geom, lit[k]);
      lo = std::min(lo, L), hi = std::max(hi, L);
    }
    uint8_t code = 0;
    if (n_lit >= min_neighbours && hi - lo <= geom.max_contrast) {
      code = 3;
    } else {
      // one term alone, judged where the display shows it most (the darkest value of the other term the
      // sample may have: full shadow for an unlit sample)
      float darkest_shadow = ks[3] ? 0.0f : 1.0f, darkest_ao = 1.0f;
      for (size_t k = 0; k < n_any; ++k) darkest_shadow = std::max(darkest_shadow, any[k][geom.ao + 1]);
      for (size_t k = 0; k < n_lit; ++k) darkest_ao = std::min(darkest_ao, lit[k][geom.ao]);
      if (n_any >= min_neighbours && spread(any, n_any, 0, darkest_shadow) <= geom.max_contrast)
        code = 1;
      else if (n_lit >= min_shadow && spread(lit, n_lit, 1, darkest_ao) <= geom.max_contrast &&
               (n_lit >= min_neighbours || (n_unlike == 0 && whole(lit, n_lit))))
        code = 2;
    }
    ok[s] = code;
    ratios[2 * s] = code == 1 ? mean(any, n_any, 0) : mean(lit, n_lit, 0);
    ratios[2 * s + 1] = mean(lit, n_lit, 1);
  }
}

void upsample(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t width, size_t normal,
              bool force, float *cur_f, int32_t *cur_key, int8_t *kinds, const ChartCheck &check,
              const GeomCheck &geom) {
  switch (width) {
    case 16:
      return upsample_rows<16>(prev_f, prev_key, n, m, width, normal, force, cur_f, cur_key, kinds, check,
                               geom);
    case 13:
      return upsample_rows<13>(prev_f, prev_key, n, m, width, normal, force, cur_f, cur_key, kinds, check,
                               geom);
    default:
      return upsample_rows<0>(prev_f, prev_key, n, m, width, normal, force, cur_f, cur_key, kinds, check,
                              geom);
  }
}

}  // namespace suture
