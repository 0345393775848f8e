#include "probe.hpp"

#include <cmath>
#include <memory>
#include <vector>

#include "hit_attributes.hpp"
#include "parallel.hpp"

namespace suture {

namespace {

constexpr size_t W = 16;  // Samples.pack's float columns

double dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// a / max(|a|, 1e-30), as trace._unit
void unit(double *a) {
  double len = std::max(std::sqrt(dot(a, a)), 1e-30);
  for (int c = 0; c < 3; ++c) a[c] /= len;
}

// ((1 - u) - v) a + u b, then + v c, in doubles (hit_attributes' order) of k-wide corners
template <typename T>
void bary(const T *corners, size_t k, int64_t t, float u, float v, double *out) {
  const T *c = corners + size_t(t) * 3 * k;
  double uu = double(u), vv = double(v), w = (1.0 - uu) - vv;
  for (size_t j = 0; j < k; ++j) {
    double s = w * double(c[j]) + uu * double(c[k + j]);
    out[j] = s + vv * double(c[2 * k + j]);
  }
}

}  // namespace

size_t probe(const EmbreeRays &es, const EmbreeRays::Pinhole &cam, const int64_t *x, const int64_t *y,
             size_t n, const ProbeScene &sc, int threads, float *f, int32_t *key) {
  std::vector<int64_t> prim(n);
  std::vector<float> u(n), v(n), ng(3 * n), dirs(3 * n);
  es.camera_hits(cam, x, y, n, threads, prim.data(), u.data(), v.data(), ng.data(), dirs.data());
  // the rays to the light's centre, one per sample: tfar -1 (not traced) for misses and surfaces facing away
  std::vector<float> lo(3 * n), ld(3 * n), lfar(n);
  std::vector<uint8_t> front(n);
  parallel_for(n, threads, 4096, [&](size_t a, size_t b) {
    for (size_t i = a; i < b; ++i) {
      float *r = f + i * W;
      int32_t *kk = key + i * 4;
      int64_t t = prim[i];
      front[i] = 0;
      lfar[i] = -1.0f;
      for (int c = 0; c < 3; ++c) lo[3 * i + c] = 0.0f, ld[3 * i + c] = 0.0f;
      if (t < 0) {  // Samples.empty's record
        for (size_t c = 0; c < W; ++c) r[c] = 0.0f;
        r[11] = 1.0f;
        r[13] = r[14] = r[15] = 1.0f;
        kk[0] = 0, kk[1] = -1, kk[2] = 0, kk[3] = 0;
        continue;
      }
      double pos[3], nrm[3], g[3], uv[2], col[3];
      bary(sc.tri, 3, t, u[i], v[i], pos);
      bary(sc.normals, 3, t, u[i], v[i], nrm);
      unit(nrm);
      for (int c = 0; c < 3; ++c) g[c] = double(ng[3 * i + c]);
      unit(g);
      double dh[3] = {double(dirs[3 * i]), double(dirs[3 * i + 1]), double(dirs[3 * i + 2])};
      double flip = dot(g, dh) > 0 ? -1.0 : 1.0;
      for (int c = 0; c < 3; ++c) g[c] *= flip;
      if (dot(nrm, g) < 0)
        for (int c = 0; c < 3; ++c) nrm[c] = -nrm[c];
      bary(sc.uv, 2, t, u[i], v[i], uv);
      for (int c = 0; c < 3; ++c) {
        r[c] = float(pos[c]);
        r[3 + c] = float(nrm[c]);
        r[6 + c] = float(g[c] * sc.eps);
      }
      r[9] = float(uv[0]), r[10] = float(uv[1]);
      r[11] = 1.0f, r[12] = 0.0f;
      if (sc.colors) {
        bary(sc.colors, 3, t, u[i], v[i], col);
        for (int c = 0; c < 3; ++c) r[13 + c] = float(col[c]);
      } else {
        r[13] = r[14] = r[15] = 1.0f;
      }
      kk[0] = int32_t(t + 1), kk[1] = int32_t(sc.cluster[t]), kk[2] = int32_t(sc.look_of[t]), kk[3] = 0;
      // the lit mask's ray from the offset point (the rounded fields' float32 sum, as complete's origins)
      double p[3], to[3], nf[3];
      for (int c = 0; c < 3; ++c) p[c] = double(r[c] + r[6 + c]), to[c] = sc.light[c] - p[c];
      double dist = std::sqrt(dot(to, to));
      for (int c = 0; c < 3; ++c) to[c] /= dist, nf[c] = double(r[3 + c]);
      front[i] = dot(nf, to) > 0;
      for (int c = 0; c < 3; ++c) lo[3 * i + c] = float(p[c]), ld[3 * i + c] = float(to[c]);
      lfar[i] = front[i] ? float(dist) : -1.0f;
    }
  });
  std::vector<uint8_t> blocked(n);
  // rays from nearby points to one point: coherent streams
  es.occluded(lo.data(), ld.data(), lfar.data(), n, true, threads, blocked.data(), true);
  size_t traced = 0;
  for (size_t i = 0; i < n; ++i) {
    traced += front[i];
    key[4 * i + 3] = int32_t(front[i] && !blocked[i]);
  }
  return traced;
}

}  // namespace suture
