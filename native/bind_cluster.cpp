// Bindings of the cluster stage's kernels: row entropies and Jensen-Shannon divergences.
#include <vector>

#include "bindings.hpp"
#include "divergence.hpp"

namespace suture {

using namespace nb::literals;

void bind_cluster(nb::module_ &m) {
  using Rows = In<float, nb::ndim<2>>;
  m.def(
      "row_entropy",
      [](Rows rows, int threads) {
        size_t mm = rows.shape(0), k = rows.shape(1);
        std::vector<double> out(mm);
        {
          nb::gil_scoped_release release;
          row_entropy(rows.data(), mm, k, out.data(), threads);
        }
        return to_numpy(std::move(out), {mm});
      },
      "rows"_a, "threads"_a = 2, "Shannon entropy (bits) of each row of a (m, k) float32 matrix.");
  m.def(
      "js_pairs",
      [](Rows rows, In<double> ent, In<double> w, In<int64_t> a, In<int64_t> b, int threads) {
        size_t mm = rows.shape(0), k = rows.shape(1), n = a.shape(0);
        check_rows(mm, "js_pairs: array sizes disagree", ent, w);
        check_rows(n, "js_pairs: array sizes disagree", b);
        check_index_range(a.data(), n, mm, "js_pairs: row index out of range");
        check_index_range(b.data(), n, mm, "js_pairs: row index out of range");
        std::vector<double> out(n);
        {
          nb::gil_scoped_release release;
          js_pairs(rows.data(), ent.data(), w.data(), mm, k, a.data(), b.data(), n, out.data(), threads);
        }
        return to_numpy(std::move(out), {n});
      },
      "rows"_a, "entropy"_a, "weights"_a, "a"_a, "b"_a, "threads"_a = 2,
      "Jensen-Shannon divergence (bits, 0..1) between rows a[i] and b[i] with weights from `weights`.");
}

}  // namespace suture
