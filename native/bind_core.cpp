// Bindings of the kernels several stages use: texel-centre rasterization (seams, render, unwrap),
// bilinear texture lookups (render's scene, seams' simulate), welding and connected components (core).
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>

#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "bindings.hpp"
#include "components.hpp"
#include "raster.hpp"
#include "shade.hpp"
#include "weld.hpp"

namespace suture {

using namespace nb::literals;

namespace {

template <typename T>
std::pair<Array<int64_t>, Array<int32_t>> weld_points(In<T, nb::ndim<2>> pts) {
  size_t n = pts.shape(0);
  int dim = int(pts.shape(1));
  require(dim >= 1 && dim <= 4, "weld: points must have 1 to 4 columns");
  std::vector<int64_t> first;
  std::vector<int32_t> inverse;
  {
    nb::gil_scoped_release release;
    weld<T>(pts.data(), n, dim, &first, &inverse);
  }
  size_t k = first.size();
  return {to_numpy(std::move(first), {k}), to_numpy(std::move(inverse), {n})};
}

}  // namespace

void bind_core(nb::module_ &m) {
  m.def(
      "components",
      [](size_t n, In<int64_t> a, In<int64_t> b) {
        require(a.shape(0) == b.shape(0), "components: edge arrays disagree in length");
        check_index_range(a.data(), a.shape(0), n, "components: node out of range");
        check_index_range(b.data(), b.shape(0), n, "components: node out of range");
        std::vector<int64_t> labels(n);
        int64_t count;
        {
          nb::gil_scoped_release release;
          count = components(n, a.data(), b.data(), a.shape(0), labels.data());
        }
        return std::make_pair(count, to_numpy(std::move(labels), {n}));
      },
      "n"_a, "a"_a, "b"_a,
      "Connected components of the undirected graph on n nodes with edges (a[i], b[i]): (count, labels "
      "in the order of each component's smallest node, as scipy's connected_components).");

  m.def(
      "rasterize",
      [](In<double, nb::shape<-1, 3, 2>> xy, int width, int height) {
        require(width > 0 && height > 0 && width <= 65536 && height <= 65536,
                "rasterize: size must be 1..65536");
        size_t count = size_t(width) * size_t(height);
        std::vector<int32_t> tri(count, -1);
        std::vector<float> bary(count * 3, 0.0f);
        {
          nb::gil_scoped_release release;
          rasterize(xy.data(), xy.shape(0), width, height, tri.data(), bary.data());
        }
        return std::make_pair(to_numpy(std::move(tri), {size_t(height), size_t(width)}),
                              to_numpy(std::move(bary), {size_t(height), size_t(width), size_t(3)}));
      },
      "xy"_a, "width"_a, "height"_a,
      "Texel-center rasterization of (n, 3, 2) pixel-space triangles: (triangle id or -1, barycentrics).");

  m.def(
      "rasterize_ids",
      [](In<double, nb::shape<-1, 3, 2>> xy, int width, int height) {
        require(width > 0 && height > 0 && width <= 65536 && height <= 65536,
                "rasterize_ids: size must be 1..65536");
        std::vector<int32_t> tri(size_t(width) * size_t(height), -1);
        {
          nb::gil_scoped_release release;
          rasterize(xy.data(), xy.shape(0), width, height, tri.data(), nullptr);
        }
        return to_numpy(std::move(tri), {size_t(height), size_t(width)});
      },
      "xy"_a, "width"_a, "height"_a,
      "rasterize's triangle ids alone (no barycentrics: a quarter of its memory).");

  m.def(
      "bilinear",
      [](nb::ndarray<nb::ndim<3>, nb::c_contig, nb::device::cpu> tex, In<double, nb::shape<-1, 2>> uv,
         int wrap_s, int wrap_t, int threads, std::optional<In<float, nb::shape<256>>> table) {
        int64_t h = int64_t(tex.shape(0)), w = int64_t(tex.shape(1)), c = int64_t(tex.shape(2));
        require(h >= 1 && w >= 1 && c >= 1, "bilinear: empty texture");
        require(wrap_s >= 0 && wrap_s <= 2 && wrap_t >= 0 && wrap_t <= 2, "bilinear: bad wrap");
        size_t n = uv.shape(0);
        std::unique_ptr<double[]> out(new double[n * size_t(c)]);
        bool f32 = tex.dtype() == nb::dtype<float>(), f64 = tex.dtype() == nb::dtype<double>();
        bool u8 = tex.dtype() == nb::dtype<uint8_t>();
        require(table ? u8 : f32 || f64,
                table ? "bilinear: a table goes with a uint8 texture"
                      : "bilinear: texture must be float32 or float64 (uint8 with a table)");
        {
          nb::gil_scoped_release release;
          if (table)
            bilinear_coded(static_cast<const uint8_t *>(tex.data()), table->data(), h, w, c, uv.data(), n,
                           Wrap(wrap_s), Wrap(wrap_t), out.get(), threads);
          else if (f32)
            bilinear(static_cast<const float *>(tex.data()), h, w, c, uv.data(), n, Wrap(wrap_s),
                     Wrap(wrap_t), out.get(), threads);
          else
            bilinear(static_cast<const double *>(tex.data()), h, w, c, uv.data(), n, Wrap(wrap_s),
                     Wrap(wrap_t), out.get(), threads);
        }
        return to_numpy(std::move(out), {n, size_t(c)});
      },
      "texture"_a, "uv"_a, "wrap_s"_a, "wrap_t"_a, "threads"_a = 2, "table"_a = nb::none(),
      "Bilinear lookups of an (H, W, C) texture at st points (0 repeat, 1 clamp, 2 mirror); a uint8 "
      "texture with a table (256 float32) is looked up as table[code].");

  m.def("weld", &weld_points<float>, "points"_a);
  m.def("weld", &weld_points<double>, "points"_a,
        "Welds rows by exact value: (first occurrence indices, inverse map).");
}

}  // namespace suture
