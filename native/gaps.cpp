#include "gaps.hpp"

#include <algorithm>
#include <cmath>

#include "texel_path.hpp"

namespace suture {

namespace {

constexpr int64_t TWIN = int64_t(1) << 31;

struct Entry {
  int64_t texel;
  double weight;
  int64_t frame;
};

struct Vertex {
  double x, y;
  std::vector<Entry> ent;
};

// One instance end's point of its chart, the key two instance ends meeting there share.
struct EndKey {
  int32_t chart;
  int64_t v;
  double x, y;
  int64_t unique;  // -1; the end itself where x or y is not a number (such an end meets none)
  int64_t e;
};

bool key_less(const EndKey &a, const EndKey &b) {
  if (a.chart != b.chart) return a.chart < b.chart;
  if (a.v != b.v) return a.v < b.v;
  if (a.x != b.x) return a.x < b.x;
  if (a.y != b.y) return a.y < b.y;
  if (a.unique != b.unique) return a.unique < b.unique;
  return a.e < b.e;
}

bool key_same(const EndKey &a, const EndKey &b) {
  return a.chart == b.chart && a.v == b.v && a.x == b.x && a.y == b.y && a.unique == b.unique;
}

// Whether p lies inside the polygon `ring` (x, y pairs) and farther than 1e-9 from its edges; the
// expressions of nonshared._strictly_inside.
bool strictly_inside(double px, double py, const std::vector<double> &ring) {
  bool inside = false;
  size_t n = ring.size() / 2;
  for (size_t k = 0; k < n; ++k) {
    double ax = ring[2 * k], ay = ring[2 * k + 1];
    double bx = ring[2 * ((k + 1) % n)], by = ring[2 * ((k + 1) % n) + 1];
    double dx = bx - ax, dy = by - ay;
    double l2 = dx * dx + dy * dy;
    double t = 0.0;
    if (l2 != 0) t = std::max(0.0, std::min(1.0, ((px - ax) * dx + (py - ay) * dy) / l2));
    double ex = px - ax - t * dx, ey = py - ay - t * dy;
    if (ex * ex + ey * ey <= 1e-18) return false;
    if ((ay > py) != (by > py) && px < ax + (py - ay) * dx / dy) inside = !inside;
  }
  return inside;
}

class Walker {
 public:
  Walker(const GapInput &in, GapOutput &out) : in_(in), out_(out) {
    size_t E = in.E;
    std::vector<EndKey> keys(4 * E);
    for (size_t k = 0; k < E; ++k)
      for (int s = 0; s < 2; ++s)
        for (int end = 0; end < 2; ++end) {
          int64_t e = int64_t(4 * k + 2 * s + end);
          const double *sg = in.seg + 8 * k + 4 * s;
          double x = sg[2 * end], y = sg[2 * end + 1];
          bool nan = std::isnan(x) || std::isnan(y);
          // + 0.0: -0.0 and 0.0 are one point, as the Python dict's keys were
          keys[size_t(e)] = {in.charts[2 * k + s], in.verts[2 * k + end], nan ? 0.0 : x + 0.0,
                             nan ? 0.0 : y + 0.0,  nan ? e : -1,          e};
        }
    std::sort(keys.begin(), keys.end(), key_less);
    sorted_.resize(keys.size());
    group_lo_.resize(keys.size());
    group_n_.resize(keys.size());
    for (size_t lo = 0; lo < keys.size();) {
      size_t hi = lo + 1;
      while (hi < keys.size() && key_same(keys[lo], keys[hi])) ++hi;
      for (size_t q = lo; q < hi; ++q) {
        sorted_[q] = keys[q].e;
        group_lo_[size_t(keys[q].e)] = int64_t(lo);
        group_n_[size_t(keys[q].e)] = int64_t(hi - lo);
      }
      lo = hi;
    }
    // the pairs at each seam vertex, in pair order
    std::vector<std::pair<int64_t, int64_t>> at(2 * E);
    for (size_t k = 0; k < E; ++k)
      for (int end = 0; end < 2; ++end) at[2 * k + size_t(end)] = {in.verts[2 * k + end], int64_t(k)};
    std::stable_sort(at.begin(), at.end(), [](const auto &a, const auto &b) { return a.first < b.first; });
    for (size_t q = 0; q < at.size(); ++q) {
      if (q == 0 || at[q].first != at[q - 1].first) {
        at_v_.push_back(at[q].first);
        at_lo_.push_back(int64_t(q));
      }
      at_k_.push_back(at[q].second);
    }
    at_lo_.push_back(int64_t(at.size()));
  }

  void run() {
    size_t n_inst = 2 * in_.E;
    seen_.assign(2 * n_inst, 0);
    for (size_t inst = 0; inst < n_inst; ++inst) {
      if (in_.kind[2 * inst] == 3) continue;
      for (int end = 0; end < 2; ++end)
        if (in_.kind[2 * inst + size_t(end)] == 2) gap(int64_t(inst), end);
    }
  }

 private:
  const GapInput &in_;
  GapOutput &out_;
  std::vector<int64_t> sorted_, group_lo_, group_n_;
  std::vector<int64_t> at_v_, at_lo_, at_k_;
  std::vector<uint8_t> seen_;

  // The other instance end at this one's point of the chart (2 * instance + end), -1 unless exactly
  // two meet there.
  int64_t next(int64_t inst, int end) const {
    size_t e = size_t(2 * inst + end);
    if (group_n_[e] != 2) return -1;
    int64_t lo = group_lo_[e];
    return sorted_[size_t(lo)] == int64_t(e) ? sorted_[size_t(lo + 1)] : sorted_[size_t(lo)];
  }

  int32_t chart_of(int64_t inst) const { return in_.charts[inst]; }

  // nonshared._frame_into
  int64_t frame_into(int32_t chart, int32_t other, int64_t v, const std::vector<int64_t> &prefer) const {
    if (other == chart) return -1;
    auto it = std::lower_bound(at_v_.begin(), at_v_.end(), v);
    if (it == at_v_.end() || *it != v) return -1;
    size_t g = size_t(it - at_v_.begin());
    const int64_t *lo = at_k_.data() + at_lo_[g], *hi = at_k_.data() + at_lo_[g + 1];
    auto test = [&](int64_t k) -> int64_t {
      int32_t c0 = in_.charts[2 * k], c1 = in_.charts[2 * k + 1];
      if (c0 == chart && c1 == other) return 2 * k + 1;
      if (c0 == other && c1 == chart) return 2 * k;
      return -2;
    };
    for (int64_t k : prefer) {
      if (std::find(lo, hi, k) == hi) continue;
      int64_t r = test(k);
      if (r != -2) return r;
    }
    for (const int64_t *k = lo; k < hi; ++k) {
      int64_t r = test(*k);
      if (r != -2) return r;
    }
    return -1;
  }

  // nonshared._cap_vertex: the intersection vertex at this instance end; `own` its own texel, -1 none.
  Vertex cap_vertex(int64_t inst, int end, int64_t &own) const {
    int64_t k = inst >> 1, s = inst & 1;
    size_t at = size_t(4 * inst + 2 * end);
    double t = in_.tu[at], u = in_.tu[at + 1];
    const double *sg = in_.seg + 8 * k + 4 * s;
    double ax = sg[0], ay = sg[1], bx = sg[2], by = sg[3];
    Vertex out{ax + t * (bx - ax), ay + t * (by - ay), {}};
    own = -1;
    int64_t ids[2] = {in_.pq[at], in_.pq[at + 1]};
    double weights[2] = {1.0 - u, u};
    for (int q = 0; q < 2; ++q) {
      int64_t side = (ids[q] & TWIN) ? 1 : 0;
      int64_t tex = ids[q] & ~TWIN;
      if (side == s) own = tex;
      out.ent.push_back({tex, weights[q], side == s ? -1 : 2 * k + side});
    }
    return out;
  }

  double cx(int64_t t) const { return double(t % in_.w) + 0.5; }
  double cy(int64_t t) const { return double(t / in_.w) + 0.5; }

  // nonshared._around: the texels of `chart` in the box around the points grown by 2 pixels.
  void around(int32_t chart, const std::vector<double> &side, std::vector<int64_t> &out) const {
    double x0 = side[0], x1 = side[0], y0 = side[1], y1 = side[1];
    for (size_t q = 0; q < side.size(); q += 2) {
      x0 = std::min(x0, side[q]), x1 = std::max(x1, side[q]);
      y0 = std::min(y0, side[q + 1]), y1 = std::max(y1, side[q + 1]);
    }
    auto clip = [](double v, int64_t hi) { return int64_t(std::min(std::max(v, 0.0), double(hi))); };
    int64_t i0 = clip(std::floor(x0 - 2), in_.w), j0 = clip(std::floor(y0 - 2), in_.h);
    int64_t i1 = clip(std::ceil(x1 + 2), in_.w), j1 = clip(std::ceil(y1 + 2), in_.h);
    for (int64_t j = j0; j < j1; ++j)
      for (int64_t i = i0; i < i1; ++i)
        if (in_.chart_img[j * in_.w + i] == chart) out.push_back(j * in_.w + i);
  }

  static void sort_unique(std::vector<int64_t> &v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  }

  std::vector<int64_t> path(int64_t start, int64_t goal, const std::vector<int64_t> &allowed,
                            const std::vector<double> &side, bool diagonal) const {
    return texel_path(start, goal, allowed.data(), allowed.size(), side.data(), side.size() / 2, in_.w,
                      diagonal);
  }

  // nonshared._Builder.gap and close_gaps for the gap starting at this instance end.
  void gap(int64_t inst, int end) {
    if (seen_[size_t(2 * inst + end)]) return;  // reached from its other end already
    int32_t chart = chart_of(inst);
    std::vector<int64_t> along{inst};
    std::vector<std::pair<int64_t, std::pair<double, double>>> border;  // seam vertex id, position
    int64_t cur = inst, j = -1;
    int cur_end = end, je = 0;
    bool closed = false;
    for (size_t it = 0; it < 4 * in_.E + 4; ++it) {
      int64_t k = cur >> 1, s = cur & 1;
      const double *sg = in_.seg + 8 * k + 4 * s;
      border.push_back({in_.verts[2 * k + cur_end], {sg[2 * cur_end], sg[2 * cur_end + 1]}});
      int64_t nx = next(cur, cur_end);
      if (nx < 0) return;
      j = nx >> 1, je = int(nx & 1);
      const int8_t *kj = in_.kind + 2 * j;
      if (kj[je] == 3 || kj[je] == 1) return;  // blocked, or the end lies inside a triangulation
      if (kj[je] == 2) {
        closed = true;
        break;
      }
      if (kj[1 - je] != 0) return;  // an edge the shared triangulation covers only at its far end
      along.push_back(j);
      cur = j, cur_end = 1 - je;
    }
    if (!closed) return;
    seen_[size_t(2 * inst + end)] = seen_[size_t(2 * j + je)] = 1;
    along.push_back(j);
    int64_t x_i, x_j;
    Vertex cap_i = cap_vertex(inst, end, x_i), cap_j = cap_vertex(j, je, x_j);
    if (x_i < 0 || x_j < 0) return;
    std::vector<int64_t> near, covered;
    for (int64_t a : along)
      near.insert(near.end(), in_.assoc + in_.assoc_at[a], in_.assoc + in_.assoc_at[a + 1]);
    sort_unique(near);
    for (int64_t a : {inst, j})
      covered.insert(covered.end(), in_.own + in_.own_at[a], in_.own + in_.own_at[a + 1]);
    sort_unique(covered);
    std::vector<int64_t> allowed;
    std::set_difference(near.begin(), near.end(), covered.begin(), covered.end(),
                        std::back_inserter(allowed));
    allowed.push_back(x_i), allowed.push_back(x_j);
    sort_unique(allowed);
    std::vector<double> side{cx(x_i), cy(x_i), cap_i.x, cap_i.y};
    for (auto &b : border) side.push_back(b.second.first), side.push_back(b.second.second);
    side.insert(side.end(), {cap_j.x, cap_j.y, cx(x_j), cy(x_j)});
    std::vector<int64_t> found = path(x_j, x_i, allowed, side, false);
    for (int tier = 0; tier < 3 && found.empty(); ++tier) {
      std::vector<int64_t> wider;
      if (tier < 2)
        wider = near;
      else
        around(chart, side, wider);
      wider.push_back(x_i), wider.push_back(x_j);
      found = path(x_j, x_i, wider, side, tier == 1);
    }
    if (found.empty()) {
      ++out_.failed;
      return;
    }
    std::vector<Vertex> ring;
    ring.push_back(std::move(cap_i));
    std::vector<int64_t> prefer;
    for (int64_t a : along) prefer.push_back(a >> 1);
    for (auto &b : border) {
      Vertex vx{b.second.first, b.second.second, {}};
      auto it = std::lower_bound(in_.value_v, in_.value_v + in_.n_value_v, b.first);
      if (it != in_.value_v + in_.n_value_v && *it == b.first) {
        size_t g = size_t(it - in_.value_v);
        for (int64_t q = in_.value_at[g]; q < in_.value_at[g + 1]; ++q)
          vx.ent.push_back({in_.value_texel[q], 1.0, frame_into(chart, in_.value_chart[q], b.first, prefer)});
      }
      ring.push_back(std::move(vx));
    }
    ring.push_back(std::move(cap_j));
    for (int64_t t : found) ring.push_back({cx(t), cy(t), {{t, 1.0, -1}}});
    std::vector<int64_t> on_path(found);
    sort_unique(on_path);
    std::vector<int64_t> extra;
    std::set_difference(allowed.begin(), allowed.end(), on_path.begin(), on_path.end(),
                        std::back_inserter(extra));
    std::vector<int64_t> pieces{((inst >> 1) * 3 + end) << 1 | (inst & 1),
                                ((j >> 1) * 3 + je) << 1 | (j & 1)};
    for (size_t q = 1; q + 1 < along.size(); ++q)
      pieces.push_back(((along[q] >> 1) * 3 + 2) << 1 | (along[q] & 1));
    polygon(chart, ring, extra, pieces);
  }

  // nonshared._Builder._polygon and _keep
  void polygon(int32_t chart, std::vector<Vertex> &ring, const std::vector<int64_t> &extra,
               const std::vector<int64_t> &pieces) {
    std::vector<Vertex *> clean;
    for (auto &v : ring) {
      if (v.ent.empty()) {
        ++out_.failed;
        return;
      }
      if (!clean.empty() && std::abs(clean.back()->x - v.x) <= 1e-9 &&
          std::abs(clean.back()->y - v.y) <= 1e-9)
        continue;  // a repeated point (a crossing exactly at a seam vertex)
      clean.push_back(&v);
    }
    if (clean.size() > 1) {
      double dx = std::abs(clean.front()->x - clean.back()->x),
             dy = std::abs(clean.front()->y - clean.back()->y);
      if ((dy > dx ? dy : dx) <= 1e-9) clean.pop_back();
    }
    if (clean.size() < 3) {
      ++out_.failed;
      return;
    }
    size_t n = clean.size();
    std::vector<double> ring_xy;
    double x0 = clean[0]->x, x1 = x0, y0 = clean[0]->y, y1 = y0;
    for (Vertex *v : clean) {
      ring_xy.push_back(v->x), ring_xy.push_back(v->y);
      x0 = std::min(x0, v->x), x1 = std::max(x1, v->x), y0 = std::min(y0, v->y), y1 = std::max(y1, v->y);
    }
    std::vector<Vertex> inner;
    for (int64_t t : extra) {
      double px = cx(t), py = cy(t);
      if (x0 < px && px < x1 && y0 < py && py < y1 && strictly_inside(px, py, ring_xy))
        inner.push_back({px, py, {{t, 1.0, -1}}});
    }
    int64_t v0 = int64_t(out_.vlen.size()), e0 = int64_t(out_.ve.size() / 3);
    auto keep = [&](const Vertex &v) {
      out_.vx.push_back(v.x), out_.vx.push_back(v.y);
      out_.vlen.push_back(int64_t(v.ent.size()));
      for (const Entry &e : v.ent)
        out_.ve.insert(out_.ve.end(), {double(e.texel), e.weight, double(e.frame)});
    };
    for (Vertex *v : clean) keep(*v);
    for (const Vertex &v : inner) keep(v);
    int64_t m = int64_t(out_.vlen.size()) - v0, rows = int64_t(out_.ve.size() / 3) - e0;
    out_.rec.insert(out_.rec.end(), {int64_t(chart), v0, m, e0, rows, int64_t(n)});
    out_.pieces.insert(out_.pieces.end(), pieces.begin(), pieces.end());
    out_.piece_at.push_back(int64_t(out_.pieces.size()));
  }
};

}  // namespace

void gap_polygons(const GapInput &in, GapOutput &out) {
  Walker walker(in, out);
  walker.run();
}

}  // namespace suture
