#include "coords.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "parallel.hpp"

namespace suture {
namespace {

struct V3 {
  double x, y, z;
};
inline V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 add(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 mul(V3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double norm(V3 a) { return std::sqrt(dot(a, a)); }
inline V3 at(const double *v, size_t i) { return {v[3 * i], v[3 * i + 1], v[3 * i + 2]}; }

constexpr double kEps = 1e-12;

// Per-point quantities of one cage edge seen from x: theta (the angle it subtends), sin and cos of theta and
// of theta / 2. Shared by the edge's two faces, so each is computed once per point.
struct EdgeAngle {
  double th, sth, cth, sh, ch;
};

struct MvcCage {
  std::vector<int32_t> ea, eb;  // unique edges
  std::vector<int32_t> fe;      // per face, the edge opposite each of its corners
};

MvcCage mvc_cage(const int32_t *cf, size_t nf) {
  MvcCage c;
  c.fe.resize(3 * nf);
  std::vector<std::pair<uint64_t, int32_t>> keys;
  keys.reserve(3 * nf);
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t i = uint32_t(cf[3 * f + (k + 1) % 3]), j = uint32_t(cf[3 * f + (k + 2) % 3]);
      uint64_t key = (uint64_t(std::min(i, j)) << 32) | std::max(i, j);
      keys.push_back({key, int32_t(3 * f + size_t(k))});
    }
  std::sort(keys.begin(), keys.end());
  for (size_t i = 0; i < keys.size(); ++i) {
    if (i == 0 || keys[i].first != keys[i - 1].first) {
      c.ea.push_back(int32_t(keys[i].first >> 32));
      c.eb.push_back(int32_t(keys[i].first & 0xffffffffu));
    }
    c.fe[size_t(keys[i].second)] = int32_t(c.ea.size() - 1);
  }
  return c;
}

void mvc_point(const double *cv, size_t nv, const int32_t *cf, size_t nf, const MvcCage &cage, V3 x,
               double *w, std::vector<V3> &u, std::vector<double> &d, std::vector<EdgeAngle> &ang) {
  std::fill(w, w + nv, 0.0);
  for (size_t i = 0; i < nv; ++i) {
    V3 p = sub(at(cv, i), x);
    d[i] = norm(p);
    if (d[i] < 1e-10) {  // on a vertex
      w[i] = 1.0;
      return;
    }
    u[i] = mul(p, 1.0 / d[i]);
  }
  // The chord l = |u_j - u_k| = 2 sin(theta / 2) gives every function of theta with one asin.
  for (size_t e = 0; e < cage.ea.size(); ++e) {
    double l = std::min(2.0, norm(sub(u[size_t(cage.ea[e])], u[size_t(cage.eb[e])])));
    EdgeAngle &g = ang[e];
    g.sh = l / 2.0;
    g.ch = std::sqrt(std::max(0.0, 1.0 - g.sh * g.sh));
    g.th = 2.0 * std::asin(g.sh);
    g.sth = 2.0 * g.sh * g.ch;
    g.cth = 1.0 - 2.0 * g.sh * g.sh;
  }
  for (size_t f = 0; f < nf; ++f) {
    int32_t id[3] = {cf[3 * f], cf[3 * f + 1], cf[3 * f + 2]};
    const EdgeAngle *g[3] = {&ang[size_t(cage.fe[3 * f])], &ang[size_t(cage.fe[3 * f + 1])],
                             &ang[size_t(cage.fe[3 * f + 2])]};
    // h = (theta_0 + theta_1 + theta_2) / 2: its sine and cosine by the addition formulas on the half angles.
    double s01 = g[0]->sh * g[1]->ch + g[0]->ch * g[1]->sh, c01 = g[0]->ch * g[1]->ch - g[0]->sh * g[1]->sh;
    double sh = s01 * g[2]->ch + c01 * g[2]->sh, ch = c01 * g[2]->ch - s01 * g[2]->sh;
    double hsum = (g[0]->th + g[1]->th + g[2]->th) / 2.0;
    if (M_PI - hsum < 1e-8) {  // on the triangle: its barycentric coordinates
      std::fill(w, w + nv, 0.0);
      double s = 0.0, b[3];
      for (int k = 0; k < 3; ++k) {
        b[k] = g[k]->sth * d[size_t(id[(k + 2) % 3])] * d[size_t(id[(k + 1) % 3])];
        s += b[k];
      }
      for (int k = 0; k < 3; ++k) w[id[k]] = b[k] / s;
      return;
    }
    double c[3], s[3];
    double det = dot(u[size_t(id[0])], cross(u[size_t(id[1])], u[size_t(id[2])]));
    double sign = det < 0 ? -1.0 : 1.0;
    bool skip = false;
    for (int k = 0; k < 3; ++k) {
      double shk = sh * g[k]->cth - ch * g[k]->sth;  // sin(h - theta_k)
      c[k] = (2.0 * sh * shk) / (g[(k + 1) % 3]->sth * g[(k + 2) % 3]->sth) - 1.0;
      s[k] = sign * std::sqrt(std::max(0.0, 1.0 - c[k] * c[k]));
      if (std::fabs(s[k]) <= 1e-9) skip = true;  // x outside t on its plane: no contribution
    }
    if (skip) continue;
    for (int k = 0; k < 3; ++k) {
      int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
      w[id[k]] +=
          (g[k]->th - c[k1] * g[k2]->th - c[k2] * g[k1]->th) / (d[size_t(id[k])] * g[k1]->sth * s[k2]);
    }
  }
  double total = 0.0;
  for (size_t i = 0; i < nv; ++i) total += w[i];
  if (std::fabs(total) > kEps)
    for (size_t i = 0; i < nv; ++i) w[i] /= total;
}

// Lipman et al.'s GCTriInt with the erratum (-sqrt(c) * beta inside the absolute value) and
// S^2 / (1 - C)^2 written as cot^2(theta / 2), which does not underflow for small theta.
// Half-angle sine and cosine from an angle's cosine and (non-negative) sine, without cancellation.
inline void half_angle(double c, double s, double *sh, double *ch) {
  if (c >= 0) {
    *ch = std::sqrt(0.5 * (1.0 + c));
    *sh = s / (2.0 * *ch);
  } else {
    *sh = std::sqrt(0.5 * (1.0 - c));
    *ch = s / (2.0 * *sh);
  }
}

double gc_tri_int(V3 p, V3 v1, V3 v2, V3 eta) {
  V3 a = sub(v2, v1), b = sub(p, v1);
  double na = norm(a), nb = norm(b);
  if (na < kEps) return 0.0;
  if (nb < kEps) return 0.0;  // p at v1: the triangle (p, v1, v2) has no area
  double cross_ab = norm(cross(a, b));
  // p on (or numerically at) the line through v1 and v2: the triangle (p, v1, v2) has no area and
  // contributes nothing. Rounding in the angles there would otherwise flip sign(sin(theta)) and add
  // the erratum's sqrt(c) * beta term alone.
  if (cross_ab <= 1e-9 * na * std::max(nb, norm(sub(p, v2)))) return 0.0;
  V3 e = sub(v1, p), g = sub(v2, p);
  double ne = norm(e), ng = norm(g);
  if (ne < kEps || ng < kEps) return 0.0;
  // alpha at v1 between (v2 - v1) and (p - v1), beta at p; sines from cross products, no acos.
  double ca = dot(a, b) / (na * nb), sa = cross_ab / (na * nb);
  double cb = dot(e, g) / (ne * ng), sb = norm(cross(e, g)) / (ne * ng);
  double beta = std::atan2(sb, cb);
  double lambda = nb * nb * sa * sa;
  double sha, cha, shb, chb;
  half_angle(ca, sa, &sha, &cha);
  half_angle(cb, sb, &shb, &chb);
  // theta / 2 for theta = pi - alpha and pi - alpha - beta: sines and cosines by the addition formulas.
  double sh[2] = {cha, cha * chb - sha * shb};
  double ch[2] = {sha, sha * chb + cha * shb};
  V3 pe = sub(p, eta);
  double c = dot(pe, pe);
  double sc = std::sqrt(c), sl = std::sqrt(lambda);
  double val[2];
  for (int k = 0; k < 2; ++k) {
    double S = 2.0 * sh[k] * ch[k], C = 1.0 - 2.0 * sh[k] * sh[k];
    double cot2 = ch[k] * ch[k] / std::max(sh[k] * sh[k], 1e-300);  // cot^2(theta / 2): no (1 - cos)^2
    double inner =
        1.0 - 2.0 * c * C / (c * (1.0 + C) + lambda + std::sqrt(lambda * lambda + lambda * c * S * S));
    double logterm = (lambda > 0 && inner > 0) ? sl * std::log(2.0 * sl * cot2 * inner) : 0.0;
    double sgn = S > 0 ? 1.0 : (S < 0 ? -1.0 : 0.0);
    double arc = c > 0 ? 2.0 * sc * std::atan(sc * C / std::sqrt(lambda + S * S * c)) : 0.0;
    val[k] = -sgn / 2.0 * (arc + logterm);
  }
  return -1.0 / (4.0 * M_PI) * std::fabs(val[0] - val[1] - sc * beta);
}

void gc_point(const double *cv, size_t nv, const int32_t *cf, size_t nf, V3 eta, double *phi, double *psi) {
  std::fill(phi, phi + nv, 0.0);
  for (size_t j = 0; j < nf; ++j) {
    int32_t id[3] = {cf[3 * j], cf[3 * j + 1], cf[3 * j + 2]};
    V3 v[3] = {sub(at(cv, size_t(id[0])), eta), sub(at(cv, size_t(id[1])), eta),
               sub(at(cv, size_t(id[2])), eta)};
    V3 n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
    double nn = norm(n);
    if (nn < kEps) {
      psi[j] = 0.0;
      continue;
    }
    n = mul(n, 1.0 / nn);
    V3 p = mul(n, dot(v[0], n));
    double I[3], II[3], s[3];
    V3 N[3];
    for (int l = 0; l < 3; ++l) {
      V3 a = v[l], b = v[(l + 1) % 3];
      double sd = dot(cross(sub(a, p), sub(b, p)), n);
      s[l] = sd < 0 ? -1.0 : 1.0;
      I[l] = gc_tri_int(p, a, b, {0, 0, 0});
      II[l] = gc_tri_int({0, 0, 0}, b, a, {0, 0, 0});
      V3 q = cross(b, a);
      double nq = norm(q);
      N[l] = nq > kEps ? mul(q, 1.0 / nq) : V3{0, 0, 0};
    }
    double Is = -std::fabs(s[0] * I[0] + s[1] * I[1] + s[2] * I[2]);
    psi[j] = -Is;
    V3 w = add(mul(n, Is), add(add(mul(N[0], II[0]), mul(N[1], II[1])), mul(N[2], II[2])));
    if (norm(w) > 1e-14) {
      for (int l = 0; l < 3; ++l) {
        double den = dot(N[(l + 1) % 3], v[l]);
        if (std::fabs(den) > kEps) phi[id[l]] += dot(N[(l + 1) % 3], w) / den;
      }
    }
  }
}

// The same Green coordinates from closed forms that share one line integral per edge.
// With the point at the origin, E_l = \int_{edge l} 1/r = log((R_b + s_b) / (R_a + s_a)) (R: distances to the
// edge's ends, s: their coordinates along it). Lipman's II_l, the integral of 1/r over the triangle (origin,
// edge l), is -1/(4 pi) delta_l E_l (delta_l: distance to the edge's line), and the signed sum of his I_l,
// the integral of 1/r over the face, is sum_l d_l E_l - |h| Omega (d_l: in-plane distance of the projected
// point to edge l, h: distance to the face's plane, Omega: the solid angle, Van Oosterom and Strackee). Three
// logs and one atan2 per face instead of six GCTriInt calls; the results agree with gc_point to rounding.
struct GreenFace {
  int32_t id[3];
  V3 n;         // unit normal
  V3 t[3];      // unit direction of edge l (vertex l to l + 1)
  V3 m[3];      // in-plane inward normal of edge l
  double L[3];  // edge lengths
  bool ok;
};

std::vector<GreenFace> green_faces(const double *cv, const int32_t *cf, size_t nf) {
  std::vector<GreenFace> out(nf);
  for (size_t j = 0; j < nf; ++j) {
    GreenFace &g = out[j];
    V3 v[3];
    for (int l = 0; l < 3; ++l) {
      g.id[l] = cf[3 * j + l];
      v[l] = at(cv, size_t(g.id[l]));
    }
    V3 n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
    double nn = norm(n);
    g.ok = nn >= kEps;
    g.n = g.ok ? mul(n, 1.0 / nn) : V3{0, 0, 0};
    for (int l = 0; l < 3; ++l) {
      V3 e = sub(v[(l + 1) % 3], v[l]);
      g.L[l] = norm(e);
      g.t[l] = g.L[l] > 0 ? mul(e, 1.0 / g.L[l]) : V3{0, 0, 0};
      g.m[l] = cross(g.n, g.t[l]);
    }
  }
  return out;
}

// R + s without cancellation: (R + s)(R - s) = delta^2.
inline double r_plus_s(double R, double s, double d2) { return s >= 0 ? R + s : d2 / (R - s); }

void gc_point_closed(const double *cv, size_t nv, const std::vector<GreenFace> &faces, V3 eta, double *phi,
                     double *psi) {
  std::fill(phi, phi + nv, 0.0);
  constexpr double k4pi = 1.0 / (4.0 * M_PI);
  for (size_t j = 0; j < faces.size(); ++j) {
    const GreenFace &g = faces[j];
    if (!g.ok) {
      psi[j] = 0.0;
      continue;
    }
    V3 a[3];
    double R[3];
    for (int l = 0; l < 3; ++l) {
      a[l] = sub(at(cv, size_t(g.id[l])), eta);
      R[l] = norm(a[l]);
    }
    double h = dot(a[0], g.n);
    double single = 0.0, II[3];
    for (int l = 0; l < 3; ++l) {
      int l1 = (l + 1) % 3;
      double sa = dot(a[l], g.t[l]), sb = sa + g.L[l];
      V3 c = cross(a[l], g.t[l]);
      double d2 = dot(c, c);
      double E = 0.0;
      if (d2 > 1e-24 * g.L[l] * g.L[l] && R[l] > 0 && R[l1] > 0) {
        if (sb <= 0)
          E = std::log((R[l] - sa) / (R[l1] - sb));
        else
          E = std::log(r_plus_s(R[l1], sb, d2) / r_plus_s(R[l], sa, d2));
      }
      II[l] = -k4pi * std::sqrt(d2) * E;
      single += -dot(a[l], g.m[l]) * E;
    }
    double det = dot(a[0], cross(a[1], a[2]));
    double den =
        R[0] * R[1] * R[2] + dot(a[0], a[1]) * R[2] + dot(a[0], a[2]) * R[1] + dot(a[1], a[2]) * R[0];
    double omega = 2.0 * std::atan2(std::fabs(det), den);
    single -= std::fabs(h) * omega;
    double Is = -k4pi * std::max(single, 0.0);
    psi[j] = -Is;
    V3 N[3];
    for (int l = 0; l < 3; ++l) {
      V3 q = cross(a[(l + 1) % 3], a[l]);
      double nq = norm(q);
      N[l] = nq > kEps ? mul(q, 1.0 / nq) : V3{0, 0, 0};
    }
    V3 w = add(mul(g.n, Is), add(add(mul(N[0], II[0]), mul(N[1], II[1])), mul(N[2], II[2])));
    if (norm(w) > 1e-14) {
      for (int l = 0; l < 3; ++l) {
        double den_l = dot(N[(l + 1) % 3], a[l]);
        if (std::fabs(den_l) > kEps) phi[g.id[l]] += dot(N[(l + 1) % 3], w) / den_l;
      }
    }
  }
}

}  // namespace

void green_closed(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points,
                  size_t n, double *phi, double *psi, int threads) {
  std::vector<GreenFace> faces = green_faces(cage_v, cage_f, nf);
  parallel_for(n, threads, 64, [&](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i)
      gc_point_closed(cage_v, nv, faces, at(points, i), phi + i * nv, psi + i * nf);
  });
}

void mean_value(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points,
                size_t n, double *weights, int threads) {
  MvcCage cage = mvc_cage(cage_f, nf);
  parallel_for(n, threads, 64, [&](size_t lo, size_t hi) {
    std::vector<V3> u(nv);
    std::vector<double> d(nv);
    std::vector<EdgeAngle> ang(cage.ea.size());
    for (size_t i = lo; i < hi; ++i)
      mvc_point(cage_v, nv, cage_f, nf, cage, at(points, i), weights + i * nv, u, d, ang);
  });
}

void green(const double *cage_v, size_t nv, const int32_t *cage_f, size_t nf, const double *points, size_t n,
           double *phi, double *psi, int threads) {
  parallel_for(n, threads, 64, [&](size_t lo, size_t hi) {
    for (size_t i = lo; i < hi; ++i)
      gc_point(cage_v, nv, cage_f, nf, at(points, i), phi + i * nv, psi + i * nf);
  });
}

void apply_blocks(const double *weights, const int64_t *cols, const int64_t *rows, const int64_t *table,
                  size_t nb, const double *src, double *out, bool accumulate, int threads) {
  // table rows: (first row in `rows`, row count, first column in `cols`, column count, first weight)
  std::vector<size_t> start(nb + 1, 0);
  for (size_t b = 0; b < nb; ++b) start[b + 1] = start[b] + size_t(table[5 * b + 1]);
  parallel_for(start[nb], threads, 4096, [&](size_t lo, size_t hi) {
    std::vector<double> local;  // the block's source rows, gathered once: the row loop reads them in order
    size_t b = size_t(std::upper_bound(start.begin(), start.end(), lo) - start.begin()) - 1, loaded = nb;
    for (size_t g = lo; g < hi; ++g) {
      while (g >= start[b + 1]) ++b;
      const int64_t *t = table + 5 * b;
      size_t r = g - start[b], k = size_t(t[3]);
      if (loaded != b) {
        local.resize(3 * k);
        for (size_t j = 0; j < k; ++j)
          for (int d = 0; d < 3; ++d) local[3 * j + size_t(d)] = src[3 * cols[t[2] + int64_t(j)] + d];
        loaded = b;
      }
      const double *w = weights + t[4] + r * k;
      const double *p = local.data();
      double x = 0, y = 0, z = 0;
      for (size_t j = 0; j < k; ++j) {
        x += w[j] * p[3 * j];
        y += w[j] * p[3 * j + 1];
        z += w[j] * p[3 * j + 2];
      }
      double *o = out + 3 * rows[t[0] + int64_t(r)];
      if (accumulate) {
        o[0] += x, o[1] += y, o[2] += z;
      } else {
        o[0] = x, o[1] = y, o[2] = z;
      }
    }
  });
}

void add_columns(const double *weights, const int64_t *rows, const int64_t *table, const int64_t *picks,
                 size_t n_picks, const double *vec, double *out) {
  for (size_t p = 0; p < n_picks; ++p) {
    const int64_t *t = table + 5 * picks[2 * p];
    size_t j = size_t(picks[2 * p + 1]), k = size_t(t[3]);
    const double *w = weights + t[4] + j, *v = vec + 3 * p;
    const int64_t *r = rows + t[0];
    for (int64_t i = 0; i < t[1]; ++i) {
      double c = w[size_t(i) * k], *o = out + 3 * r[i];
      o[0] += c * v[0], o[1] += c * v[1], o[2] += c * v[2];
    }
  }
}

}  // namespace suture
