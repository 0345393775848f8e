// Bindings of the seams stage's kernels: the sewing table and its sampler (Algorithm 1), the table's
// cell lists, the gap path search and the strips' coverage test.
#include <climits>
#include <cmath>
#include <memory>
#include <vector>

#include "bindings.hpp"
#include "closings.hpp"
#include "cover.hpp"
#include "dilate.hpp"
#include "gaps.hpp"
#include "sewing.hpp"
#include "texel_path.hpp"

namespace suture {

using namespace nb::literals;

namespace {

// The arrays of one atlas's sewing table (pipeline/seams/sewing.py ContinuityMap._pack builds them),
// every bound the sampler relies on checked once here. The table keeps the arrays alive and the
// sampler reads them in place: they must not be written while the table exists.
class NativeSewingTable {
 public:
  // the arrays' types, per shared triangle (T), seam pair (E) or non-shared triangle (M)
  using Cells = In<int32_t, nb::ndim<2>>;  // (h + 1, w + 1) per cell, (h, w) the chart map
  using Quadrants = In<uint8_t, nb::ndim<2>>;
  using I32 = In<int32_t>;
  using I64 = In<int64_t>;
  using F64 = In<double>;
  using Pos = In<double, nb::shape<-1, 2, 3, 2>>;     // (T, side, corner, xy)
  using Texel = In<int64_t, nb::shape<-1, 3>>;        // (T, corner)
  using ToTwin = In<double, nb::shape<-1, 2, 2, 3>>;  // (E, side, 2 x 3 matrix)
  using Segment = In<double, nb::shape<-1, 2, 4>>;    // (E, side, ax ay bx by)
  using Frame = In<double, nb::shape<-1, 2, 2, 2>>;   // (E, side, 2 x 2 matrix)
  using PairChart = In<int32_t, nb::shape<-1, 2>>;    // (E, side)
  using NsPos = In<double, nb::shape<-1, 3, 2>>;      // (M, corner, xy)
  using NsTri = In<int32_t, nb::shape<-1, 3>>;        // (M, corner)

  NativeSewingTable(int width, int height, Cells cell_start, Cells cell_count, Quadrants quadrants,
                    I32 entries, Pos pos, Texel texel, I32 pair, ToTwin to_twin, Segment segment, Frame frame,
                    Cells chart, PairChart pair_chart, double band, NsPos ns_pos, NsTri ns_tri, I32 ns_start,
                    I64 ns_texel, F64 ns_weight, I32 ns_frame)
      : cell_start_(std::move(cell_start)),
        cell_count_(std::move(cell_count)),
        quadrants_(std::move(quadrants)),
        entries_(std::move(entries)),
        pos_(std::move(pos)),
        texel_(std::move(texel)),
        pair_(std::move(pair)),
        to_twin_(std::move(to_twin)),
        segment_(std::move(segment)),
        frame_(std::move(frame)),
        chart_(std::move(chart)),
        pair_chart_(std::move(pair_chart)),
        ns_pos_(std::move(ns_pos)),
        ns_tri_(std::move(ns_tri)),
        ns_start_(std::move(ns_start)),
        ns_texel_(std::move(ns_texel)),
        ns_weight_(std::move(ns_weight)),
        ns_frame_(std::move(ns_frame)) {
    const int w = width, h = height;
    require(w >= 0 && h >= 0, "bad sewing table size");
    // cells are (h + 1) x (w + 1) for an (h, w) texture
    size_t rows = size_t(h) + 1, cols = size_t(w) + 1, cells = rows * cols;
    size_t T = pos_.shape(0), E = to_twin_.shape(0);
    require(cell_start_.shape(0) == rows && cell_start_.shape(1) == cols && cell_count_.shape(0) == rows &&
                cell_count_.shape(1) == cols && quadrants_.shape(0) == rows && quadrants_.shape(1) == cols,
            "sewing cells do not match the texture size");
    check_rows(T, "sewing triangle arrays disagree in length", texel_, pair_);
    check_rows(E, "sewing triangle arrays disagree in length", segment_, frame_, pair_chart_);
    require(chart_.shape(0) == size_t(h) && chart_.shape(1) == size_t(w),
            "sewing chart map does not match the texture size");
    for (size_t i = 0; i < cells; ++i) {
      int64_t a = cell_start_.data()[i], k = cell_count_.data()[i];
      if (k < 0 || (k > 0 && (a < 0 || size_t(a + k) > entries_.shape(0))))
        throw FormatError("sewing cell list out of range");
    }
    size_t M = ns_pos_.shape(0), V = ns_start_.shape(0) ? ns_start_.shape(0) - 1 : 0, R = ns_texel_.shape(0);
    require(ns_tri_.shape(0) == M && ns_start_.shape(0) >= 1 && ns_weight_.shape(0) == R &&
                ns_frame_.shape(0) == R,
            "non-shared triangle arrays disagree in length");
    check_offsets(ns_start_.data(), V, R, "non-shared vertex rows out of range");
    check_index_range(ns_tri_.data(), 3 * M, V, "non-shared triangle vertex out of range");
    const int64_t texels = int64_t(w) * h;
    for (size_t r = 0; r < R; ++r) {
      require(ns_texel_.data()[r] >= 0 && ns_texel_.data()[r] < texels, "non-shared texel out of range");
      require(ns_frame_.data()[r] >= -1 && ns_frame_.data()[r] < int64_t(2 * E),
              "non-shared frame out of range");
    }
    for (size_t i = 0; i < entries_.shape(0); ++i) {
      int32_t e = entries_.data()[i];
      if (e >= 0 ? size_t(e >> 1) >= T + M : (e == INT32_MIN || size_t(-(e + 1) >> 1) >= E))
        throw FormatError("sewing entry out of range");
    }
    for (size_t i = 0; i < T; ++i) {
      require(pair_.data()[i] >= 0 && size_t(pair_.data()[i]) < E, "sewing pair out of range");
      for (size_t m = 0; m < 3; ++m) {
        int64_t raw = texel_.data()[3 * i + m];
        require(raw >= 0 && (raw & 0x7fffffff) < texels, "sewing texel out of range");
      }
    }
    view_ = {w,
             h,
             cell_start_.data(),
             cell_count_.data(),
             quadrants_.data(),
             entries_.data(),
             pos_.data(),
             texel_.data(),
             pair_.data(),
             to_twin_.data(),
             segment_.data(),
             frame_.data(),
             chart_.data(),
             pair_chart_.data(),
             band,
             int64_t(T),
             ns_pos_.data(),
             ns_tri_.data(),
             ns_start_.data(),
             ns_texel_.data(),
             ns_weight_.data(),
             ns_frame_.data()};
  }

  const SewingView &view() const { return view_; }

 private:
  Cells cell_start_, cell_count_;
  Quadrants quadrants_;
  I32 entries_;
  Pos pos_;
  Texel texel_;
  I32 pair_;
  ToTwin to_twin_;
  Segment segment_;
  Frame frame_;
  Cells chart_;
  PairChart pair_chart_;
  NsPos ns_pos_;
  NsTri ns_tri_;
  I32 ns_start_;
  I64 ns_texel_;
  F64 ns_weight_;
  I32 ns_frame_;
  SewingView view_{};
};

}  // namespace

void bind_seams(nb::module_ &m) {
  using Table = NativeSewingTable;
  nb::class_<Table>(m, "SewingTable",
                    "A sewing table for sew_sample: an atlas's (height, width) texel grid, its (height + 1, "
                    "width + 1) cells' lists of sewing triangles, the triangles and seam instances, and the "
                    "non-shared triangulation (ContinuityMap._pack's arrays). Every index is checked once, "
                    "here; the arrays are kept and read in place, and must not be written afterwards.")
      .def(nb::init<int, int, Table::Cells, Table::Cells, Table::Quadrants, Table::I32, Table::Pos,
                    Table::Texel, Table::I32, Table::ToTwin, Table::Segment, Table::Frame, Table::Cells,
                    Table::PairChart, double, Table::NsPos, Table::NsTri, Table::I32, Table::I64, Table::F64,
                    Table::I32>(),
           "width"_a, "height"_a, "cell_start"_a, "cell_count"_a, "quadrants"_a, "entries"_a, "pos"_a,
           "texel"_a, "pair"_a, "to_twin"_a, "segment"_a, "frame"_a, "chart"_a, "pair_chart"_a, "band"_a,
           "ns_pos"_a, "ns_tri"_a, "ns_start"_a, "ns_texel"_a, "ns_weight"_a, "ns_frame"_a)
      .def_prop_ro("width", [](const Table &t) { return t.view().w; })
      .def_prop_ro("height", [](const Table &t) { return t.view().h; });

  m.def(
      "sew_sample",
      [](In<float, nb::ndim<3>> tex, int wrap_s, int wrap_t, const Table &table,
         In<double, nb::shape<-1, 2>> uv, bool tangent, int threads, bool explain, int left, int top,
         int own_width, int own_height) -> nb::object {
        const SewingView &s = table.view();
        require(left >= 0 && top >= 0 && own_width >= 0 && own_height >= 0 &&
                    (own_width == 0) == (own_height == 0) && left + own_width <= s.w &&
                    top + own_height <= s.h,
                "the texture's place on the sewing grid lies outside it");
        Origin origin{left, top, own_width, own_height};
        int c = int(tex.shape(2));
        require(c >= 1 && c <= 16, "texture must have 1 to 16 channels");
        require(tex.shape(0) == size_t(s.h) && tex.shape(1) == size_t(s.w),
                "sewing cells do not match the texture size");
        size_t n = uv.shape(0);
        std::vector<float> out(n * size_t(c));
        std::vector<uint8_t> how(explain ? n : 0);
        {
          nb::gil_scoped_release release;
          sew_sample(tex.data(), c, wrap_s, wrap_t, s, uv.data(), n, out.data(), tangent, threads,
                     explain ? how.data() : nullptr, origin);
        }
        nb::object values = nb::cast(to_numpy(std::move(out), {n, size_t(c)}));
        if (!explain) return values;
        return nb::make_tuple(values, to_numpy(std::move(how), {n}));
      },
      "texture"_a, "wrap_s"_a, "wrap_t"_a, "table"_a, "uv"_a, "tangent"_a = false, "threads"_a = 2,
      "explain"_a = false, "left"_a = 0, "top"_a = 0, "own_width"_a = 0, "own_height"_a = 0,
      "Sewing the Seams' filter (Algorithm 1) of a texture (the table's height x width) at st points: (n, "
      "channels) float32, and with explain, also how each point was filtered. A grid grown beyond the "
      "texture the points are of (charts beyond a clamped edge): that texture's own_width x own_height "
      "texels start at grid texel (left, top), and `texture` is the grown one.");
  m.def(
      "sew_cells",
      [](In<double, nb::shape<-1, 2, 3, 2>> pos, In<int32_t> pair, int w, int h, In<int64_t> known,
         int64_t n_inst) {
        size_t T = pos.shape(0);
        check_rows(T, "sewing triangle arrays disagree in length", pair);
        require(w >= 1 && h >= 1 && n_inst >= 1, "bad sewing table size");
        std::vector<int64_t> cells;
        std::vector<uint8_t> bits;
        std::vector<int32_t> entries;
        {
          nb::gil_scoped_release release;
          sew_cells(pos.data(), pair.data(), T, w, h, known.data(), known.shape(0), n_inst, cells, bits,
                    entries);
        }
        size_t n = cells.size();
        return nb::make_tuple(to_numpy(std::move(cells), {n}), to_numpy(std::move(bits), {n}),
                              to_numpy(std::move(entries), {n}));
      },
      "pos"_a, "pair"_a, "width"_a, "height"_a, "known"_a, "n_inst"_a,
      "The cells each sewing triangle copy overlaps (where its seam instance is listed), with quadrant "
      "bits.");
  m.def(
      "seam_cells",
      [](In<double, nb::shape<-1, 4>> seg, In<double, nb::shape<-1, 2>> third, In<int32_t, nb::ndim<2>> chart,
         double band) {
        size_t n = seg.shape(0);
        check_rows(n, "seam instance arrays disagree in length", third);
        require(n <= size_t(INT32_MAX), "too many seam instances");
        int h = int(chart.shape(0)), w = int(chart.shape(1));
        require(w >= 1 && h >= 1, "bad chart map size");
        check_finite(seg.data(), 4 * n, "seam segment is not finite");
        std::vector<int64_t> cells;
        std::vector<int32_t> inst;
        {
          nb::gil_scoped_release release;
          seam_cells(seg.data(), third.data(), n, chart.data(), w, h, band, cells, inst);
        }
        size_t k = cells.size();
        return nb::make_tuple(to_numpy(std::move(cells), {k}), to_numpy(std::move(inst), {k}));
      },
      "segments"_a, "thirds"_a, "chart"_a, "band"_a,
      "The cells listing each seam instance (near it, on its face's side, not where bilinear is exact).");
  m.def(
      "cell_lists",
      [](In<int32_t> cell, In<uint8_t> bits, In<int32_t> entry, int64_t n_cells) {
        size_t n = cell.shape(0);
        check_rows(n, "cell list arrays disagree in length", bits, entry);
        require(n_cells >= 1 && n_cells <= INT32_MAX && n <= size_t(INT32_MAX), "bad cell list size");
        size_t c = size_t(n_cells);
        check_index_range(cell.data(), n, c, "cell list cell out of range");
        std::unique_ptr<int32_t[]> start(new int32_t[c]), count(new int32_t[c]), sorted(new int32_t[n]);
        std::unique_ptr<uint8_t[]> quadrants(new uint8_t[c]);
        {
          nb::gil_scoped_release release;
          cell_lists(cell.data(), bits.data(), entry.data(), n, c, start.get(), count.get(), quadrants.get(),
                     sorted.get());
        }
        return nb::make_tuple(to_numpy(std::move(start), {c}), to_numpy(std::move(count), {c}),
                              to_numpy(std::move(quadrants), {c}), to_numpy(std::move(sorted), {n}));
      },
      "cell"_a, "bits"_a, "entry"_a, "n_cells"_a,
      "The cells' lists of (cell, quadrant bits, entry) rows: (start, count, quadrants) per cell and the "
      "entries grouped by cell, ascending within one (start 0 for an empty cell).");
  m.def(
      "gap_polygons",
      [](In<double, nb::shape<-1, 2, 4>> seg, In<int64_t, nb::shape<-1, 2>> verts,
         In<int32_t, nb::shape<-1, 2>> charts, In<int8_t, nb::shape<-1, 2>> kind,
         In<double, nb::shape<-1, 2, 2>> tu, In<int64_t, nb::shape<-1, 2, 2>> pq, In<int64_t> own_at,
         In<int64_t> own, In<int64_t> assoc_at, In<int64_t> assoc, In<int64_t> value_v, In<int64_t> value_at,
         In<int64_t> value_texel, In<int32_t> value_chart, In<int32_t, nb::ndim<2>> chart) {
        size_t E = seg.shape(0), h = chart.shape(0), w = chart.shape(1);
        require(h >= 1 && w >= 1 && h <= (size_t(1) << 24) && w <= (size_t(1) << 24),
                "bad gap chart map size");
        int64_t n_tex = int64_t(h) * int64_t(w);
        check_rows(E, "gap pair arrays disagree in length", verts, charts);
        check_rows(2 * E, "gap instance arrays disagree in length", kind, tu, pq);
        require(own_at.shape(0) == 2 * E + 1 && assoc_at.shape(0) == 2 * E + 1,
                "gap offsets disagree in length");
        check_offsets(own_at.data(), 2 * E, own.shape(0), "gap own texel offsets out of range");
        check_offsets(assoc_at.data(), 2 * E, assoc.shape(0), "gap associated texel offsets out of range");
        check_finite(seg.data(), 8 * E, "gap seam segments are not finite");
        auto texel_ok = [n_tex](int64_t t) { return t >= 0 && t < n_tex; };
        check_index_range(own.data(), own.shape(0), size_t(n_tex), "gap own texel out of range");
        check_index_range(assoc.data(), assoc.shape(0), size_t(n_tex), "gap associated texel out of range");
        const int64_t twin = int64_t(1) << 31;
        for (size_t q = 0; q < 4 * E; ++q) {
          int8_t k = kind.data()[q];
          require(k >= 0 && k <= 3, "gap end kind out of range");
          require((k == 3) == (kind.data()[q ^ 1] == 3), "gap instance blocked at one end only");
          if (k != 2) continue;
          require(std::isfinite(tu.data()[2 * q]) && std::isfinite(tu.data()[2 * q + 1]),
                  "gap cap is not finite");
          for (int c = 0; c < 2; ++c) {
            int64_t id = pq.data()[2 * q + size_t(c)];
            require(id >= 0 && texel_ok(id & ~twin), "gap cap vertex out of range");
          }
        }
        size_t V = value_v.shape(0);
        require(value_at.shape(0) == V + 1, "gap value offsets disagree in length");
        check_offsets(value_at.data(), V, value_texel.shape(0), "gap value offsets out of range");
        check_rows(value_texel.shape(0), "gap value arrays disagree in length", value_chart);
        for (size_t q = 1; q < V; ++q)
          require(value_v.data()[q - 1] < value_v.data()[q], "gap value vertices not sorted");
        check_index_range(value_texel.data(), value_texel.shape(0), size_t(n_tex),
                          "gap value texel out of range");
        GapInput in;
        in.E = E, in.seg = seg.data(), in.verts = verts.data(), in.charts = charts.data(),
        in.kind = kind.data();
        in.tu = tu.data(), in.pq = pq.data(), in.own_at = own_at.data(), in.own = own.data();
        in.assoc_at = assoc_at.data(), in.assoc = assoc.data(), in.n_value_v = V, in.value_v = value_v.data();
        in.value_at = value_at.data(), in.value_texel = value_texel.data(),
        in.value_chart = value_chart.data();
        in.chart_img = chart.data(), in.w = int64_t(w), in.h = int64_t(h);
        GapOutput out;
        {
          nb::gil_scoped_release release;
          gap_polygons(in, out);
        }
        size_t nv = out.vlen.size(), nr = out.ve.size() / 3, np_ = out.rec.size() / 6, ne = out.pieces.size();
        return nb::make_tuple(to_numpy(std::move(out.vx), {nv, 2}), to_numpy(std::move(out.vlen), {nv}),
                              to_numpy(std::move(out.ve), {nr, 3}), to_numpy(std::move(out.rec), {np_, 6}),
                              to_numpy(std::move(out.piece_at), {np_ + 1}),
                              to_numpy(std::move(out.pieces), {ne}), out.failed);
      },
      "segments"_a, "vertices"_a, "charts"_a, "kind"_a, "tu"_a, "pq"_a, "own_at"_a, "own"_a, "assoc_at"_a,
      "assoc"_a, "value_v"_a, "value_at"_a, "value_texel"_a, "value_chart"_a, "chart"_a,
      "The non-shared triangulation's gaps (pipeline/seams/nonshared.py): walked along every chart border "
      "from cap to cap, each gap's texel path and polygon; (xy, entries per vertex, texel/weight/frame rows, "
      "per polygon chart/first vertex/vertices/first row/rows/ring vertices, piece offsets, pieces, "
      "failed).");
  m.def(
      "strip_closings",
      [](In<double, nb::shape<-1, 2>> pts, In<double, nb::shape<-1, 2, 2>> axis,
         In<int64_t, nb::shape<2, 2, -1, 8>> rank, In<int64_t, nb::shape<-1, 2>> segs, In<int64_t> seg_at) {
        size_t K = axis.shape(0), n = pts.shape(0), m = segs.shape(0);
        require(rank.shape(2) == K && seg_at.shape(0) == K + 1, "strip closing arrays disagree in length");
        check_offsets(seg_at.data(), K, m, "strip closing segment offsets out of range");
        for (size_t q = 0; q < 4 * K * 8; ++q)
          require(rank.data()[q] >= -1 && rank.data()[q] < int64_t(n), "strip closing rank out of range");
        check_index_range(segs.data(), 2 * m, n, "strip closing segment out of range");
        std::unique_ptr<int64_t[]> options(new int64_t[K * 12]), ranks(new int64_t[K * 12]),
            found(new int64_t[K * 2]);
        {
          nb::gil_scoped_release release;
          strip_closings(K, pts.data(), axis.data(), rank.data(), segs.data(), seg_at.data(), options.get(),
                         ranks.get(), found.get());
        }
        return nb::make_tuple(to_numpy(std::move(options), {K, 2, 3, 2}),
                              to_numpy(std::move(ranks), {K, 2, 3, 2}), to_numpy(std::move(found), {K, 2}));
      },
      "points"_a, "axis"_a, "rank"_a, "segments"_a, "segment_at"_a,
      "Up to three closings per seam pair end of the shared triangulations' strips "
      "(pipeline/seams/strips.py): "
      "(options (K, 2, 3, 2) own and twin point, their ranks, found (K, 2)).");
  m.def(
      "texel_paths",
      [](In<int64_t> start, In<int64_t> goal, In<int64_t> allowed, In<int64_t> allowed_at,
         In<double, nb::shape<-1, 2>> line, In<int64_t> line_at, int64_t width, bool diagonal, int threads) {
        size_t G = start.shape(0);
        require(width >= 1, "bad texel path width");
        require(goal.shape(0) == G && allowed_at.shape(0) == G + 1 && line_at.shape(0) == G + 1,
                "texel path arrays disagree in length");
        check_offsets(allowed_at.data(), G, allowed.shape(0), "texel path allowed offsets out of range");
        check_offsets(line_at.data(), G, line.shape(0), "texel path line offsets out of range");
        check_finite(line.data(), 2 * line.shape(0), "texel path line is not finite");
        auto texel_ok = [](int64_t t) { return t >= 0 && t < (int64_t(1) << 48); };
        for (size_t g = 0; g < G; ++g)
          require(texel_ok(start.data()[g]) && texel_ok(goal.data()[g]), "texel path end out of range");
        for (size_t k = 0; k < allowed.shape(0); ++k)
          require(texel_ok(allowed.data()[k]), "texel path texel out of range");
        std::vector<int64_t> paths, path_at;
        {
          nb::gil_scoped_release release;
          texel_paths(G, start.data(), goal.data(), allowed.data(), allowed_at.data(), line.data(),
                      line_at.data(), width, diagonal, threads, paths, path_at);
        }
        size_t n = paths.size();
        return nb::make_tuple(to_numpy(std::move(paths), {n}), to_numpy(std::move(path_at), {G + 1}));
      },
      "start"_a, "goal"_a, "allowed"_a, "allowed_at"_a, "line"_a, "line_at"_a, "width"_a,
      "diagonal"_a = false, "threads"_a = 2,
      "Shortest texel paths start -> goal through each search's allowed texels whose steps cross no segment "
      "of its polyline: (paths, offsets); an empty path where there is none.");
  m.def(
      "points_covered",
      [](In<double, nb::shape<-1, 2>> pts, In<double, nb::shape<-1, 3, 2>> corners, In<int64_t> lo,
         In<int64_t> hi, double eps) {
        size_t n = pts.shape(0);
        int64_t T = int64_t(corners.shape(0));
        check_rows(n, "covered: arrays disagree in length", lo, hi);
        for (size_t q = 0; q < n; ++q)
          require(lo.data()[q] >= 0 && hi.data()[q] >= lo.data()[q] && hi.data()[q] <= T,
                  "covered: triangle range out of bounds");
        std::unique_ptr<uint8_t[]> out(new uint8_t[n]);
        {
          nb::gil_scoped_release release;
          points_covered(pts.data(), n, corners.data(), lo.data(), hi.data(), eps, out.get());
        }
        return to_numpy(std::move(out), {n});
      },
      "points"_a, "corners"_a, "lo"_a, "hi"_a, "eps"_a,
      "Whether each point lies inside one of the triangles lo[q] .. hi[q], farther than eps from their "
      "edges.");
  m.def(
      "dilate_rings",
      [](Out<float, nb::ndim<3>> img, In<uint8_t, nb::ndim<2>> filled, int rings, bool keep) -> nb::object {
        size_t h = img.shape(0), w = img.shape(1), c = img.shape(2);
        require(filled.shape(0) == h && filled.shape(1) == w, "dilation mask does not match the image");
        require(h >= 1 && w >= 1 && c >= 1 && h <= size_t(INT32_MAX) && w <= size_t(INT32_MAX) && c <= 64,
                "bad image size to dilate");
        require(rings >= 0 && rings <= 250, "dilation rings out of range (0..250)");
        std::vector<int64_t> changed;
        std::vector<float> old;
        {
          nb::gil_scoped_release release;
          dilate_rings(img.data(), int(h), int(w), int(c), filled.data(), rings, keep ? &changed : nullptr,
                       keep ? &old : nullptr);
        }
        if (!keep) return nb::none();
        size_t n = changed.size();
        return nb::make_tuple(to_numpy(std::move(changed), {n}), to_numpy(std::move(old), {n, c}));
      },
      "image"_a, "filled"_a, "rings"_a, "keep"_a = false,
      "Ordinary padding in place: `rings` rings of empty texels take the mean of their filled "
      "8-neighbours (wrapping; pipeline/seams/texels.py dilate); with keep, returns (the flat indices of "
      "the texels it changed, their values before) to undo it.");
}

}  // namespace suture
