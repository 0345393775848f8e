// Bindings of the cages stage's kernels: cage coordinates (mean value, Green) and the deformation's
// dense weight blocks.
#include <nanobind/stl/pair.h>

#include <vector>

#include "bindings.hpp"
#include "coords.hpp"

namespace suture {

using namespace nb::literals;

namespace {

using CageV = In<double, nb::shape<-1, 3>>;
using CageF = In<int32_t, nb::shape<-1, 3>>;
using BlockTable = In<int64_t, nb::shape<-1, 5>>;  // per block: row start, rows, column start, columns,
                                                   // weight start

void check_cage(const CageV &v, const CageF &f) {
  check_index_range(f.data(), f.shape(0) * 3, v.shape(0), "cage face index out of range");
}

using GreenKernel = void (*)(const double *, size_t, const int32_t *, size_t, const double *, size_t,
                             double *, double *, int);

auto green_binding(GreenKernel kernel) {
  return [kernel](CageV cv, CageF cf, CageV pts, int threads) {
    check_cage(cv, cf);
    size_t n = pts.shape(0), nv = cv.shape(0), nf = cf.shape(0);
    std::vector<double> phi(n * nv), psi(n * nf);
    {
      nb::gil_scoped_release release;
      kernel(cv.data(), nv, cf.data(), nf, pts.data(), n, phi.data(), psi.data(), threads);
    }
    return std::make_pair(to_numpy(std::move(phi), {n, nv}), to_numpy(std::move(psi), {n, nf}));
  };
}

}  // namespace

void bind_cages(nb::module_ &m) {
  m.def(
      "mean_value",
      [](CageV cv, CageF cf, CageV pts, int threads) {
        check_cage(cv, cf);
        size_t n = pts.shape(0), nv = cv.shape(0);
        std::vector<double> w(n * nv);
        {
          nb::gil_scoped_release release;
          mean_value(cv.data(), nv, cf.data(), cf.shape(0), pts.data(), n, w.data(), threads);
        }
        return to_numpy(std::move(w), {n, nv});
      },
      "cage_vertices"_a, "cage_faces"_a, "points"_a, "threads"_a = 2,
      "Mean value coordinates (n, cage vertices) of points in a closed triangle cage.");
  m.def("green_gctriint", green_binding(&green), "cage_vertices"_a, "cage_faces"_a, "points"_a,
        "threads"_a = 2,
        "Green coordinates by Lipman et al.'s GCTriInt (the reference green() is checked against).");
  m.def("green", green_binding(&green_closed), "cage_vertices"_a, "cage_faces"_a, "points"_a, "threads"_a = 2,
        "Green coordinates (phi per cage vertex, psi per cage face) of points in a closed, outward cage.");

  m.def(
      "apply_blocks",
      [](In<double> w, In<int64_t> cols, In<int64_t> rows, BlockTable table, CageV src,
         Out<double, nb::shape<-1, 3>> out, bool accumulate, int threads) {
        size_t nb_ = table.shape(0), m_ = src.shape(0), n_ = out.shape(0);
        for (size_t b = 0; b < nb_; ++b) {
          const int64_t *t = table.data() + 5 * b;
          require(t[0] >= 0 && t[1] >= 0 && t[2] >= 0 && t[3] >= 0 && t[4] >= 0 &&
                      size_t(t[0] + t[1]) <= rows.shape(0) && size_t(t[2] + t[3]) <= cols.shape(0) &&
                      size_t(t[4] + t[1] * t[3]) <= w.shape(0),
                  "weight block out of range");
        }
        check_index_range(cols.data(), cols.shape(0), m_, "block column out of range");
        check_index_range(rows.data(), rows.shape(0), n_, "block row out of range");
        nb::gil_scoped_release release;
        apply_blocks(w.data(), cols.data(), rows.data(), table.data(), nb_, src.data(), out.data(),
                     accumulate, threads);
      },
      "weights"_a, "cols"_a, "rows"_a, "table"_a, "src"_a, "out"_a, "accumulate"_a, "threads"_a = 2,
      "out[rows] (+)= dense weight blocks times src[cols]: a *Cages binding's deformation.");
  m.def(
      "add_columns",
      [](In<double> w, In<int64_t> rows, BlockTable table, In<int64_t, nb::shape<-1, 2>> picks,
         In<double, nb::shape<-1, 3>> vec, Out<double, nb::shape<-1, 3>> out) {
        size_t np_ = picks.shape(0), nb_ = table.shape(0), n_ = out.shape(0);
        check_rows(np_, "add_columns: one vector per pick", vec);
        for (size_t p = 0; p < np_; ++p) {  // only the picked blocks are checked: the cost of a move
          int64_t b = picks.data()[2 * p], j = picks.data()[2 * p + 1];
          require(b >= 0 && size_t(b) < nb_, "add_columns: block out of range");
          const int64_t *t = table.data() + 5 * b;
          require(t[0] >= 0 && t[1] >= 0 && t[3] >= 0 && t[4] >= 0 && j >= 0 && j < t[3] &&
                      size_t(t[0] + t[1]) <= rows.shape(0) && size_t(t[4] + t[1] * t[3]) <= w.shape(0),
                  "add_columns: weight block out of range");
          check_index_range(rows.data() + t[0], size_t(t[1]), n_, "add_columns: block row out of range");
        }
        nb::gil_scoped_release release;
        add_columns(w.data(), rows.data(), table.data(), picks.data(), np_, vec.data(), out.data());
      },
      "weights"_a, "rows"_a, "table"_a, "picks"_a, "vec"_a, "out"_a,
      "out[rows] += weight-block columns times one vector each: the points' change when sources move.");
}

}  // namespace suture
