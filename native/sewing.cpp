#include "sewing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "parallel.hpp"

namespace suture {
namespace {

inline int64_t wrap(int64_t i, int64_t n, int mode) {
  if (mode == 1) return i < 0 ? 0 : (i >= n ? n - 1 : i);
  if (mode == 2) {
    int64_t period = 2 * n, k = ((i % period) + period) % period;
    return k >= n ? period - 1 - k : k;
  }
  return ((i % n) + n) % n;
}

// The same arithmetic, in the same order, as the numpy bilinear (render.scene.bilinear).
void bilinear(const float *tex, int w, int h, int c, int ws, int wt, double u, double v, double *o) {
  double x = u * w - 0.5, y = (1.0 - v) * h - 0.5;
  double x0 = std::floor(x), y0 = std::floor(y), fx = x - x0, fy = y - y0;
  int64_t xa = wrap(int64_t(x0), w, ws), xb = wrap(int64_t(x0) + 1, w, ws);
  int64_t ya = wrap(int64_t(y0), h, wt), yb = wrap(int64_t(y0) + 1, h, wt);
  const float *p00 = tex + (ya * w + xa) * c, *p01 = tex + (ya * w + xb) * c;
  const float *p10 = tex + (yb * w + xa) * c, *p11 = tex + (yb * w + xb) * c;
  for (int k = 0; k < c; ++k) {
    double top = double(p00[k]) * (1 - fx) + double(p01[k]) * fx;
    double bottom = double(p10[k]) * (1 - fx) + double(p11[k]) * fx;
    o[k] = top * (1 - fy) + bottom * fy;
  }
}

// Bilinear over the corners whose texel belongs to chart `chart_id` only (weights renormalized), so a
// lookup near a chart's edge never reads the gutter or another chart. False when no corner is in it.
bool chart_bilinear(const float *tex, const int32_t *chart, int32_t chart_id, int w, int h, int c, int ws,
                    int wt, double u, double v, double *o) {
  double x = u * w - 0.5, y = (1.0 - v) * h - 0.5;
  double x0 = std::floor(x), y0 = std::floor(y), fx = x - x0, fy = y - y0;
  int64_t xs[2] = {wrap(int64_t(x0), w, ws), wrap(int64_t(x0) + 1, w, ws)};
  int64_t ys[2] = {wrap(int64_t(y0), h, wt), wrap(int64_t(y0) + 1, h, wt)};
  double wx[2] = {1 - fx, fx}, wy[2] = {1 - fy, fy}, total = 0.0;
  for (int k = 0; k < c; ++k) o[k] = 0.0;
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) {
      int64_t t = ys[b] * w + xs[a];
      if (chart[t] != chart_id) continue;
      double wt_ = wx[a] * wy[b];
      total += wt_;
      for (int k = 0; k < c; ++k) o[k] += wt_ * double(tex[t * c + k]);
    }
  if (total <= 1e-12) return false;
  for (int k = 0; k < c; ++k) o[k] /= total;
  return true;
}

inline double seg_dist(const double *s, double px, double py) {
  double dx = s[2] - s[0], dy = s[3] - s[1], l2 = dx * dx + dy * dy;
  double t = l2 > 0 ? ((px - s[0]) * dx + (py - s[1]) * dy) / l2 : 0.0;
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  double ex = px - (s[0] + t * dx), ey = py - (s[1] + t * dy);
  return std::sqrt(ex * ex + ey * ey);
}

// Rotates a tangent-space vector stored as 2 v - 1 by an orthogonal 2x2 map (uv space).
inline void rotate_tangent(const double *m, double *o) {
  double x = 2 * o[0] - 1, y = 2 * o[1] - 1;
  o[0] = 0.5 * (m[0] * x + m[1] * y + 1);
  o[1] = 0.5 * (m[2] * x + m[3] * y + 1);
}

// The sewing triangle holding pixel point (px, py) among the lists of cell `cell` (Algorithm 1's
// search; `bit`: the quarter of the cell the point lies in), given the nearest listed seam instance
// (near_pair, near_side) at distance `near`: round 0 the nearest pair's shared triangles, round 1 (off
// the seam; on it, the twin chart's point must read the same triangle) the other shared triangles of
// its chart, round 2 the non-shared triangles. Sets hit (shared triangle) or ns_hit (non-shared), the
// barycentrics hb and way (1 or 2); leaves them when no triangle holds the point.
void find(const SewingView &s, size_t cell, int bit, double px, double py, double near, int32_t near_pair,
          int32_t near_side, int32_t &hit, int32_t &hit_side, int32_t &ns_hit, double *hb, uint8_t &way) {
  if (!((s.quadrants[cell] >> bit) & 1)) return;  // no listed triangle reaches the point's quarter
  const int32_t count = s.cell_count[cell];
  const int32_t *e = s.entries + s.cell_start[cell];
  int32_t near_chart = near_pair >= 0 ? s.pair_chart[size_t(near_pair) * 2 + size_t(near_side)] : -1;
  for (int round = 0; round < 3 && hit < 0 && ns_hit < 0; ++round) {
    if (round == 1 && near <= 1e-7) continue;
    for (int32_t k = 0; k < count && hit < 0 && ns_hit < 0; ++k) {
      if (e[k] < 0) continue;
      int32_t t = e[k] >> 1, side = e[k] & 1;
      const double *P;
      if (t >= s.T) {
        if (round != 2) continue;
        P = s.ns_pos + size_t(t - s.T) * 6;
      } else {
        bool nearest = s.pair[t] == near_pair && side == near_side;
        if (round == 2 || (round == 0) != nearest ||
            (round == 1 && s.pair_chart[size_t(s.pair[t]) * 2 + size_t(side)] != near_chart))
          continue;
        P = s.pos + (size_t(t) * 2 + size_t(side)) * 6;
      }
      double ax = P[0], ay = P[1], bx = P[2], by = P[3], cx = P[4], cy = P[5];
      double det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy);
      if (std::fabs(det) < 1e-300) continue;
      double b0 = ((by - cy) * (px - cx) + (cx - bx) * (py - cy)) / det;
      double b1 = ((cy - ay) * (px - cx) + (ax - cx) * (py - cy)) / det;
      double b2 = 1.0 - b0 - b1;
      // within 1e-7 pixels of the triangle: a tolerance in distance, not in barycentrics,
      // so a sliver's long edge (a seam edge beside a texel centre on it) still holds its points
      const double reach = -1e-7 / std::fabs(det);
      if (b0 >= reach * std::hypot(bx - cx, by - cy) && b1 >= reach * std::hypot(ax - cx, ay - cy) &&
          b2 >= reach * std::hypot(ax - bx, ay - by)) {
        if (t >= s.T)
          ns_hit = t - int32_t(s.T), way = 2;
        else
          hit = t, hit_side = side, way = 1;
        hb[0] = b0, hb[1] = b1, hb[2] = b2;
      }
    }
  }
}

}  // namespace

void sew_sample(const float *tex, int c, int wrap_s, int wrap_t, const SewingView &s, const double *uv,
                size_t n, float *out, bool tangent, int threads, uint8_t *how, const Origin &origin) {
  const int w = s.w, h = s.h;
  const bool grown = origin.w > 0;  // the table's grid grows beyond the texture the points are of
  const double ow = grown ? origin.w : w, oh = grown ? origin.h : h;
  parallel_for(n, threads, 4096, [&](size_t lo, size_t hi) {
    double val[16], tmp[16];
    for (size_t q = lo; q < hi; ++q) {
      double u = uv[2 * q], v = uv[2 * q + 1];
      double x = u * ow + origin.left - 0.5, y = (1.0 - v) * oh + origin.top - 0.5;
      if (grown) u = (x + 0.5) / w, v = 1.0 - (y + 0.5) / h;  // the point on the grid, for lookups
      double fi = std::floor(x), fj = std::floor(y);
      bool done = false, listed = false;
      uint8_t way = 0;
      if (fi >= -1 && fi <= w - 1 && fj >= -1 && fj <= h - 1) {
        size_t cell = size_t(fj + 1) * size_t(w + 1) + size_t(fi + 1);
        int32_t count = s.cell_count[cell];
        if (count > 0) {
          listed = true;
          double px = x + 0.5, py = y + 0.5;
          int bit = 2 * int(y - fj >= 0.5) + int(x - fi >= 0.5);
          const int32_t *e = s.entries + s.cell_start[cell];
          // The nearest seam instance among the listed triangles' decides (ties: the lower pair): both
          // sides of a seam pick the same pair, so they read the same triangle.
          double near = std::numeric_limits<double>::infinity();
          int32_t near_pair = -1, near_side = 0;
          for (int32_t k = 0; k < count; ++k) {
            if (e[k] >= 0 && (e[k] >> 1) >= s.T) continue;  // a non-shared triangle: no seam instance
            int32_t inst = e[k] >= 0 ? 2 * s.pair[e[k] >> 1] + (e[k] & 1) : -e[k] - 1;
            int32_t side = inst & 1, pr = inst >> 1;
            double d = seg_dist(s.segment + (size_t(pr) * 2 + size_t(side)) * 4, px, py);
            if (d < near || (d == near && (pr < near_pair || (pr == near_pair && side < near_side))))
              near = d, near_pair = pr, near_side = side;
          }
          int32_t hit = -1, hit_side = near_side, ns_hit = -1;
          double hb[3] = {0, 0, 0};
          find(s, cell, bit, px, py, near, near_pair, near_side, hit, hit_side, ns_hit, hb, way);
          if (hit < 0 && ns_hit < 0 && near_pair >= 0 && near <= s.band) {
            // No triangle holds the point: one just off a chart's corner, outside the gap triangles
            // there (a float32 uv on the seam lands there as often as not). The triangles at the nearest
            // point of the nearest seam instance hold its value: the limit of the values inside the
            // chart, and the same as the twin chart's at that seam point.
            const double *g = s.segment + (size_t(near_pair) * 2 + size_t(near_side)) * 4;
            double dx = g[2] - g[0], dy = g[3] - g[1], l2 = dx * dx + dy * dy;
            double t = l2 > 0 ? ((px - g[0]) * dx + (py - g[1]) * dy) / l2 : 0.0;
            t = t < 0 ? 0 : (t > 1 ? 1 : t);
            double qx = g[0] + t * dx, qy = g[1] + t * dy;
            double qi = std::floor(qx - 0.5), qj = std::floor(qy - 0.5);
            if (qi >= -1 && qi <= w - 1 && qj >= -1 && qj <= h - 1) {
              size_t qcell = size_t(qj + 1) * size_t(w + 1) + size_t(qi + 1);
              int qbit = 2 * int(qy - 0.5 - qj >= 0.5) + int(qx - 0.5 - qi >= 0.5);
              if (s.cell_count[qcell] > 0) {
                find(s, qcell, qbit, qx, qy, 0.0, near_pair, near_side, hit, hit_side, ns_hit, hb, way);
                if (hit >= 0 || ns_hit >= 0) way = 5;
              }
            }
          }
          if (ns_hit >= 0) {
            for (int k = 0; k < c; ++k) val[k] = 0;
            for (int m = 0; m < 3; ++m) {
              int32_t v = s.ns_tri[size_t(ns_hit) * 3 + size_t(m)];
              for (int32_t r = s.ns_start[v]; r < s.ns_start[v + 1]; ++r) {
                const float *p = tex + s.ns_texel[r] * c;
                for (int k = 0; k < c; ++k) tmp[k] = p[k];
                if (tangent && c >= 2 && s.ns_frame[r] >= 0) {
                  // a texel of the nearest seam instance's twin chart turns by that seam's own frame,
                  // so both sides of it agree exactly; a third chart's by the frame stored with it
                  int32_t f = s.ns_frame[r];
                  int32_t from = s.pair_chart[size_t(f >> 1) * 2 + size_t(f & 1)];
                  if (near_pair >= 0 && from == s.pair_chart[size_t(near_pair) * 2 + size_t(1 - near_side)])
                    f = 2 * near_pair + (1 - near_side);
                  rotate_tangent(s.frame + size_t(f) * 4, tmp);
                }
                for (int k = 0; k < c; ++k) val[k] += hb[m] * s.ns_weight[r] * tmp[k];
              }
            }
            done = true;
          } else if (hit >= 0) {
            for (int k = 0; k < c; ++k) val[k] = 0;
            for (int m = 0; m < 3; ++m) {
              int64_t raw = s.texel[size_t(hit) * 3 + size_t(m)];
              int64_t twin = (raw >> 31) & 1, tx = raw & 0x7fffffff;
              const float *p = tex + tx * c;
              for (int k = 0; k < c; ++k) tmp[k] = p[k];
              // a vertex from the other instance's chart carries that chart's tangent frame
              if (tangent && c >= 2 && twin != hit_side)
                rotate_tangent(s.frame + (size_t(s.pair[hit]) * 2 + size_t(twin)) * 4, tmp);
              for (int k = 0; k < c; ++k) val[k] += hb[m] * tmp[k];
            }
            done = true;
          } else if (near_pair >= 0 && near <= s.band) {
            // No triangle holds the point (a chart corner): the mean of both instances' values, each
            // bilinear over its own chart's texels only, is the same seen from either side and never
            // reads a gutter.
            const double *M = s.to_twin + (size_t(near_pair) * 2 + size_t(near_side)) * 6;
            double tx = M[0] * px + M[1] * py + M[2], ty = M[3] * px + M[4] * py + M[5];
            int32_t own = s.pair_chart[size_t(near_pair) * 2 + size_t(near_side)];
            int32_t other = s.pair_chart[size_t(near_pair) * 2 + size_t(1 - near_side)];
            bool ok0 = chart_bilinear(tex, s.chart, own, w, h, c, wrap_s, wrap_t, u, v, val);
            bool ok1 =
                chart_bilinear(tex, s.chart, other, w, h, c, wrap_s, wrap_t, tx / w, 1.0 - ty / h, tmp);
            if (ok1 && tangent && c >= 2)
              rotate_tangent(s.frame + (size_t(near_pair) * 2 + size_t(1 - near_side)) * 4, tmp);
            if (!ok0 && !ok1) {  // neither chart has a texel in reach (tiny charts): plain lookups
              bilinear(tex, w, h, c, wrap_s, wrap_t, u, v, val);
              bilinear(tex, w, h, c, wrap_s, wrap_t, tx / w, 1.0 - ty / h, tmp);
              if (tangent && c >= 2)
                rotate_tangent(s.frame + (size_t(near_pair) * 2 + size_t(1 - near_side)) * 4, tmp);
              ok0 = ok1 = true;
            }
            if (ok0 && ok1)
              for (int k = 0; k < c; ++k) val[k] = 0.5 * (val[k] + tmp[k]);
            else if (ok1)
              for (int k = 0; k < c; ++k) val[k] = tmp[k];
            done = true;
            way = 3;
          }
        }
      }
      if (!done) bilinear(tex, w, h, c, wrap_s, wrap_t, u, v, val);
      for (int k = 0; k < c; ++k) out[q * size_t(c) + size_t(k)] = float(val[k]);
      if (how) how[q] = done ? way : listed ? 4 : 0;
    }
  });
}

}  // namespace suture

namespace suture {
namespace {

constexpr double kEps = 1e-9;

// Clips the convex polygon (in, n points) to the closed box grown by kEps, ping-ponging between the two
// 16-point buffers; sets *out to the one holding the result and returns its count.
int clip_box(const double *in, int n, double x0, double y0, double x1, double y1, double *buf0, double *buf1,
             const double **out) {
  const double lim[4] = {x0 - kEps, x1 + kEps, y0 - kEps, y1 + kEps};
  const double *a = in;
  double *bufs[2] = {buf0, buf1};
  for (int plane = 0; plane < 4 && n > 0; ++plane) {
    double *b = bufs[plane & 1];
    int axis = plane / 2, m = 0;
    double sign = plane % 2 ? -1.0 : 1.0;  // keep sign * (p - lim) >= 0
    for (int k = 0; k < n && m < 15; ++k) {
      const double *p = a + 2 * k, *q = a + 2 * (k + 1 == n ? 0 : k + 1);
      double dp = sign * (p[axis] - lim[plane]), dq = sign * (q[axis] - lim[plane]);
      if (dp >= 0) b[2 * m] = p[0], b[2 * m + 1] = p[1], ++m;
      if ((dp >= 0) != (dq >= 0)) {
        double s = dp / (dp - dq);
        b[2 * m] = p[0] + s * (q[0] - p[0]), b[2 * m + 1] = p[1] + s * (q[1] - p[1]), ++m;
      }
    }
    n = m;
    a = b;
  }
  *out = a;
  return n;
}

// Whether a polygon clipped to a box reaches the box's half-open part [x0, x1) x [y0, y1), the points
// a lookup assigns to it (floor): some point must lie left of x1 and some above y1 (the polygon is
// convex, so then one lies in both). Touching only the right or bottom edge does not count.
bool half_open(const double *a, int n, double x1, double y1) {
  bool left = false, above = false;
  for (int k = 0; k < n; ++k) left |= a[2 * k] < x1 - kEps, above |= a[2 * k + 1] < y1 - kEps;
  return left && above;
}

}  // namespace

void sew_cells(const double *pos, const int32_t *pair, size_t T, int w, int h, const int64_t *known,
               size_t n_known, int64_t n_inst, std::vector<int64_t> &cells, std::vector<uint8_t> &bits,
               std::vector<int32_t> &entries) {
  // Two fixed halves of the triangles, each filling its own lists: the result is the same on any machine.
  const int parts = 2;
  std::vector<std::vector<int64_t>> pc(parts);
  std::vector<std::vector<uint8_t>> pb(parts);
  std::vector<std::vector<int32_t>> pe(parts);
  auto run = [&](int part) {
    size_t lo = T * size_t(part) / parts, hi = T * size_t(part + 1) / parts;
    for (size_t t = lo; t < hi; ++t) {
      for (int side = 0; side < 2; ++side) {
        const double *P = pos + (t * 2 + size_t(side)) * 6;
        double lx = std::min(std::min(P[0], P[2]), P[4]), hx = std::max(std::max(P[0], P[2]), P[4]);
        double ly = std::min(std::min(P[1], P[3]), P[5]), hy = std::max(std::max(P[1], P[3]), P[5]);
        auto clampi = [](double v, int a, int b) { return int(std::max(double(a), std::min(double(b), v))); };
        int i0 = clampi(std::floor(lx - 0.5), -1, w - 1), i1 = clampi(std::floor(hx - 0.5), -1, w - 1);
        int j0 = clampi(std::floor(ly - 0.5), -1, h - 1), j1 = clampi(std::floor(hy - 0.5), -1, h - 1);
        int64_t inst = 2 * int64_t(pair[t]) + side;
        for (int j = j0; j <= j1; ++j)
          for (int i = i0; i <= i1; ++i) {
            int64_t cell = int64_t(j + 1) * (w + 1) + (i + 1), key = cell * n_inst + inst;
            if (!std::binary_search(known, known + n_known, key)) continue;
            double x0 = i + 0.5, y0 = j + 0.5;
            double b0[32], b1[32], b2[32], b3[32];
            const double *poly, *sub;
            int np_ = clip_box(P, 3, x0, y0, x0 + 1, y0 + 1, b0, b1, &poly);
            if (!half_open(poly, np_, x0 + 1, y0 + 1)) continue;
            uint8_t q = 0;
            for (int qy = 0; qy < 2; ++qy)
              for (int qx = 0; qx < 2; ++qx) {
                double ax = x0 + 0.5 * qx, ay = y0 + 0.5 * qy;
                int ns = clip_box(poly, np_, ax, ay, ax + 0.5, ay + 0.5, b2, b3, &sub);
                if (half_open(sub, ns, ax + 0.5, ay + 0.5)) q |= uint8_t(1 << (2 * qy + qx));
              }
            pc[size_t(part)].push_back(cell);
            pb[size_t(part)].push_back(q);
            pe[size_t(part)].push_back(int32_t(2 * t + size_t(side)));
          }
      }
    }
  };
  parallel_for(size_t(parts), parts, 1, [&](size_t lo, size_t hi) {
    for (size_t k = lo; k < hi; ++k) run(int(k));
  });
  for (int k = 0; k < parts; ++k) {
    cells.insert(cells.end(), pc[size_t(k)].begin(), pc[size_t(k)].end());
    bits.insert(bits.end(), pb[size_t(k)].begin(), pb[size_t(k)].end());
    entries.insert(entries.end(), pe[size_t(k)].begin(), pe[size_t(k)].end());
  }
}

namespace {

// Cells (j, i) in -1 .. h - 1 x -1 .. w - 1 whose span (i + 0.5 .. i + 1.5) meets the segment's box
// grown by `grow`, visited as f(j, i).
template <class F>
void cells_near(const double *s, double grow, int w, int h, F f) {
  auto lo = [](double v, int top) { return int(std::max(-1.0, std::min(double(top), std::floor(v - 0.5)))); };
  int i0 = lo(std::min(s[0], s[2]) - grow, w - 1), i1 = lo(std::max(s[0], s[2]) + grow, w - 1);
  int j0 = lo(std::min(s[1], s[3]) - grow, h - 1), j1 = lo(std::max(s[1], s[3]) + grow, h - 1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) f(j, i);
}

// Whether segment s (ax, ay, bx, by) meets the closed square of half-side r around (cx, cy): Liang-Barsky.
bool meets_square(const double *s, double cx, double cy, double r) {
  double lo = 0.0, hi = 1.0;
  for (int axis = 0; axis < 2; ++axis) {
    double a = s[axis], d = s[2 + axis] - a, c = axis ? cy : cx;
    double e0 = c - r - a, e1 = c + r - a;
    if (std::fabs(d) < 1e-300) {
      if (e0 > 0 || e1 < 0) return false;
      continue;
    }
    double t0 = e0 / d, t1 = e1 / d;
    if (t0 > t1) std::swap(t0, t1);
    lo = std::max(lo, t0), hi = std::min(hi, t1);
    if (lo > hi) return false;
  }
  return true;
}

}  // namespace

void seam_cells(const double *seg, const double *third, size_t n, const int32_t *chart, int w, int h,
                double band, std::vector<int64_t> &cells, std::vector<int32_t> &inst) {
  const int64_t W1 = int64_t(w) + 1;
  std::vector<uint8_t> exact(size_t(W1) * size_t(h + 1), 0);
  for (int j = 0; j + 1 < h; ++j)
    for (int i = 0; i + 1 < w; ++i) {
      int32_t c = chart[size_t(j) * size_t(w) + size_t(i)];
      if (c >= 0 && c == chart[size_t(j) * size_t(w) + size_t(i) + 1] &&
          c == chart[size_t(j + 1) * size_t(w) + size_t(i)] &&
          c == chart[size_t(j + 1) * size_t(w) + size_t(i) + 1])
        exact[size_t(j + 1) * size_t(W1) + size_t(i + 1)] = 1;
    }
  for (size_t k = 0; k < n; ++k)
    cells_near(seg + 4 * k, 1.0, w, h, [&](int j, int i) {
      if (meets_square(seg + 4 * k, i + 1.0, j + 1.0, 0.5 + kEps))
        exact[size_t(j + 1) * size_t(W1) + size_t(i + 1)] = 0;
    });
  for (size_t k = 0; k < n; ++k) {
    const double *s = seg + 4 * k;
    double abx = s[2] - s[0], aby = s[3] - s[1], len = std::max(std::hypot(abx, aby), 1e-300);
    double toward = abx * (third[2 * k + 1] - s[1]) - aby * (third[2 * k] - s[0]);
    toward = toward > 0 ? 1.0 : (toward < 0 ? -1.0 : 0.0);
    // the largest signed distance of the cell's corners toward the face: centre's plus half the extent
    double spread = 0.5 * (std::fabs(abx) + std::fabs(aby)) / len;
    cells_near(s, band + 1.0, w, h, [&](int j, int i) {
      size_t cell = size_t(j + 1) * size_t(W1) + size_t(i + 1);
      if (exact[cell]) return;
      double cx = i + 1.0, cy = j + 1.0;
      if (seg_dist(s, cx, cy) > band + 0.75) return;
      double reach = toward * (abx * (cy - s[1]) - aby * (cx - s[0])) / len + (toward != 0 ? spread : 0.0);
      if (reach < -1e-6) return;
      cells.push_back(int64_t(cell));
      inst.push_back(int32_t(k));
    });
  }
}

void cell_lists(const int32_t *cell, const uint8_t *bits, const int32_t *entry, size_t n, size_t n_cells,
                int32_t *start, int32_t *count, uint8_t *quadrants, int32_t *sorted) {
  std::fill(count, count + n_cells, 0);
  std::fill(quadrants, quadrants + n_cells, uint8_t(0));
  for (size_t k = 0; k < n; ++k) {
    ++count[cell[k]];
    quadrants[cell[k]] |= bits[k];
  }
  int32_t at = 0;  // each cell's run begins where the cells before it end
  for (size_t c = 0; c < n_cells; ++c) start[c] = at, at += count[c];
  for (size_t k = 0; k < n; ++k) sorted[start[cell[k]]++] = entry[k];  // start: the run's cursor
  for (size_t c = 0; c < n_cells; ++c) {
    start[c] -= count[c];  // the cursor stopped at the run's end
    if (count[c] > 1) std::sort(sorted + start[c], sorted + start[c] + count[c]);
    if (!count[c]) start[c] = 0;
  }
}

}  // namespace suture
