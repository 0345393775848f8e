// Python bindings of the native core (suture._native).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/unique_ptr.h>

#include <vector>

#include "accessor.hpp"
#include "divergence.hpp"
#include "errors.hpp"
#include "gltf_io.hpp"
#include "raster.hpp"
#include "weld.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

template <typename T>
using Array = nb::ndarray<nb::numpy, T>;

template <typename T>
Array<T> to_numpy(std::vector<T> &&v, std::initializer_list<size_t> shape) {
  auto *heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void *p) noexcept { delete static_cast<std::vector<T> *>(p); });
  return Array<T>(heap->data(), shape, owner);
}

template <typename T>
std::pair<Array<int64_t>, Array<int32_t>> weld_points(
    nb::ndarray<const T, nb::ndim<2>, nb::c_contig, nb::device::cpu> pts) {
  size_t n = pts.shape(0);
  int dim = int(pts.shape(1));
  if (dim < 1 || dim > 4) throw suture::FormatError("weld: points must have 1 to 4 columns");
  std::vector<int64_t> first;
  std::vector<int32_t> inverse;
  {
    nb::gil_scoped_release release;
    suture::weld<T>(pts.data(), n, dim, &first, &inverse);
  }
  size_t k = first.size();
  return {to_numpy(std::move(first), {k}), to_numpy(std::move(inverse), {n})};
}

}  // namespace

NB_MODULE(_native, m) {
  m.doc() = "suture native core: tinygltf I/O and kernels";
  nb::exception<suture::FormatError>(m, "FormatError", PyExc_ValueError);

  nb::class_<suture::Document>(m, "Document")
      .def_prop_ro("warnings", [](const suture::Document &d) { return d.warnings; })
      .def_prop_ro("accessor_count", [](const suture::Document &d) { return d.model.accessors.size(); })
      .def(
          "accessor_float",
          [](const suture::Document &d, int index) -> nb::object {
            int ncomp = 0;
            size_t n = 0;
            if (const void *p =
                    suture::packed_view(d.model, index, TINYGLTF_COMPONENT_TYPE_FLOAT, &ncomp, &n))
              return nb::cast(nb::ndarray<nb::numpy, const float>(p, {n, size_t(ncomp)}, nb::find(&d)));
            size_t count = 0;
            std::vector<float> v;
            {
              nb::gil_scoped_release release;
              v = suture::decode_float(d.model, index, &ncomp, &count);
            }
            return nb::cast(to_numpy(std::move(v), {count, size_t(ncomp)}));
          },
          "index"_a,
          "Accessor `index` as a (count, components) float32 array (a read-only view of the buffer when "
          "the data is packed float32, else decoded).")
      .def(
          "accessor_indices",
          [](const suture::Document &d, int index) -> nb::object {
            int one = 0;
            size_t n = 0;
            if (const void *p =
                    suture::packed_view(d.model, index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, &one, &n))
              return nb::cast(nb::ndarray<nb::numpy, const uint32_t>(p, {n}, nb::find(&d)));
            size_t count = 0;
            std::vector<uint32_t> v;
            {
              nb::gil_scoped_release release;
              v = suture::decode_indices(d.model, index, &count);
            }
            return nb::cast(to_numpy(std::move(v), {count}));
          },
          "index"_a, "Index accessor `index` as a (count,) uint32 array (a read-only view when packed).")
      .def(
          "image_bytes",
          [](const suture::Document &d, int index) {
            if (index < 0 || size_t(index) >= d.model.images.size())
              throw suture::FormatError("image " + std::to_string(index) + " does not exist");
            const auto &img = d.model.images[size_t(index)].image;
            return nb::bytes(reinterpret_cast<const char *>(img.data()), img.size());
          },
          "index"_a, "The encoded bytes of image `index` as stored in the file.");

  m.def(
      "load_gltf",
      [](const std::string &path, bool binary, bool allow_external) {
        nb::gil_scoped_release release;
        return suture::load_gltf(path, binary, allow_external);
      },
      "path"_a, "binary"_a, "allow_external"_a = false);

  m.def(
      "load_gltf_text",
      [](const std::string &json, const std::string &base_dir, bool allow_external) {
        nb::gil_scoped_release release;
        return suture::load_gltf_text(json, base_dir, allow_external);
      },
      "json"_a, "base_dir"_a, "allow_external"_a = false);

  m.def(
      "write_gltf",
      [](const std::string &json, nb::bytes bin, const std::string &bin_uri, const std::string &out_path,
         bool binary) {
        const auto *p = static_cast<const unsigned char *>(bin.data());
        std::vector<unsigned char> data(p, p + bin.size());
        nb::gil_scoped_release release;
        suture::write_gltf(json, data, bin_uri, out_path, binary);
      },
      "json"_a, "bin"_a, "bin_uri"_a, "out_path"_a, "binary"_a);

  m.def(
      "rasterize",
      [](nb::ndarray<const double, nb::shape<-1, 3, 2>, nb::c_contig, nb::device::cpu> xy, int width,
         int height) {
        if (width <= 0 || height <= 0 || width > 65536 || height > 65536)
          throw suture::FormatError("rasterize: size must be 1..65536");
        size_t count = size_t(width) * size_t(height);
        std::vector<int32_t> tri(count, -1);
        std::vector<float> bary(count * 3, 0.0f);
        {
          nb::gil_scoped_release release;
          suture::rasterize(xy.data(), xy.shape(0), width, height, tri.data(), bary.data());
        }
        return std::make_pair(to_numpy(std::move(tri), {size_t(height), size_t(width)}),
                              to_numpy(std::move(bary), {size_t(height), size_t(width), size_t(3)}));
      },
      "xy"_a, "width"_a, "height"_a,
      "Texel-center rasterization of (n, 3, 2) pixel-space triangles: (triangle id or -1, barycentrics).");

  using Rows = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  using Vec = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  using Idx = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  m.def(
      "row_entropy",
      [](Rows rows, int threads) {
        size_t mm = rows.shape(0), k = rows.shape(1);
        std::vector<double> out(mm);
        {
          nb::gil_scoped_release release;
          suture::row_entropy(rows.data(), mm, k, out.data(), threads);
        }
        return to_numpy(std::move(out), {mm});
      },
      "rows"_a, "threads"_a = 2, "Shannon entropy (bits) of each row of a (m, k) float32 matrix.");
  m.def(
      "js_pairs",
      [](Rows rows, Vec ent, Vec w, Idx a, Idx b, int threads) {
        size_t mm = rows.shape(0), k = rows.shape(1), n = a.shape(0);
        if (ent.shape(0) != mm || w.shape(0) != mm || b.shape(0) != n)
          throw suture::FormatError("js_pairs: array sizes disagree");
        for (size_t i = 0; i < n; ++i)
          if (a.data()[i] < 0 || size_t(a.data()[i]) >= mm || b.data()[i] < 0 || size_t(b.data()[i]) >= mm)
            throw suture::FormatError("js_pairs: row index out of range");
        std::vector<double> out(n);
        {
          nb::gil_scoped_release release;
          suture::js_pairs(rows.data(), ent.data(), w.data(), mm, k, a.data(), b.data(), n, out.data(),
                           threads);
        }
        return to_numpy(std::move(out), {n});
      },
      "rows"_a, "entropy"_a, "weights"_a, "a"_a, "b"_a, "threads"_a = 2,
      "Jensen-Shannon divergence (bits, 0..1) between rows a[i] and b[i] with weights from `weights`.");

  m.def("weld", &weld_points<float>, "points"_a);
  m.def("weld", &weld_points<double>, "points"_a,
        "Welds rows by exact value: (first occurrence indices, inverse map).");
}
