// Python bindings of the native core (suture._native).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/unique_ptr.h>

#include <climits>
#include <cmath>
#include <memory>
#include <vector>

#include "accessor.hpp"
#include "coords.hpp"
#include "cover.hpp"
#include "divergence.hpp"
#include "errors.hpp"
#include "gltf_io.hpp"
#include "raster.hpp"
#include "raygen.hpp"
#include "sewing.hpp"
#include "shade.hpp"
#include "texel_path.hpp"
#include "upsample.hpp"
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

// An uninitialized buffer handed to numpy (for outputs the kernel writes in full, so pages are first
// touched by the kernel's threads rather than zeroed by one).
template <typename T>
Array<T> to_numpy(std::unique_ptr<T[]> &&v, std::initializer_list<size_t> shape) {
  T *data = v.release();
  nb::capsule owner(data, [](void *p) noexcept { delete[] static_cast<T *>(p); });
  return Array<T>(data, shape, owner);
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

  using Pts = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  using Nrm = nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  using Keys = nb::ndarray<const uint32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  using Out3 = nb::ndarray<float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  using Out1 = nb::ndarray<float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  // The rays go into the caller's buffers (reused chunk after chunk: fresh pages cost a fault and a
  // zeroing each); they must hold at least points * k rows.
  m.def(
      "ao_rays",
      [](Pts points, Nrm normals, Keys keys, int k, Out3 origins, Out3 dirs, int threads) {
        size_t n = points.shape(0);
        if (normals.shape(0) != n || keys.shape(0) != n || k < 0)
          throw suture::FormatError("ao_rays: sizes disagree");
        size_t total = n * size_t(k);
        if (origins.shape(0) < total || dirs.shape(0) < total)
          throw suture::FormatError("ao_rays: ray buffers too small");
        nb::gil_scoped_release release;
        suture::ao_rays(points.data(), normals.data(), keys.data(), n, k, origins.data(), dirs.data(),
                        threads);
      },
      "points"_a, "normals"_a, "keys"_a, "k"_a, "origins"_a, "dirs"_a, "threads"_a = 2,
      "k cosine-weighted AO rays per point (float32 origins, directions) into the first points * k rows "
      "of the buffers, seeded by the pixel keys.");
  m.def(
      "light_rays",
      [](Pts points, Nrm normals, Keys keys, int k, std::array<double, 3> center, double radius, Out3 origins,
         Out3 dirs, Out1 far, nb::ndarray<uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> front,
         int threads) {
        size_t n = points.shape(0);
        if (normals.shape(0) != n || keys.shape(0) != n || k < 0)
          throw suture::FormatError("light_rays: sizes disagree");
        size_t total = n * size_t(k);
        if (origins.shape(0) < total || dirs.shape(0) < total || far.shape(0) < total ||
            front.shape(0) < total)
          throw suture::FormatError("light_rays: ray buffers too small");
        nb::gil_scoped_release release;
        suture::light_rays(points.data(), normals.data(), keys.data(), n, k, center.data(), radius,
                           origins.data(), dirs.data(), far.data(), front.data(), threads);
      },
      "points"_a, "normals"_a, "keys"_a, "k"_a, "center"_a, "radius"_a, "origins"_a, "dirs"_a, "far"_a,
      "front"_a, "threads"_a = 2,
      "k rays per point to uniform points on a spherical light (origins, unit directions, distances, "
      "in-front mask) into the first points * k rows of the buffers.");

  m.def(
      "upsample",
      [](nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu> f,
         nb::ndarray<const int32_t, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu> key, size_t n, size_t m,
         size_t normal, bool force,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> cluster_chart,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> chart_map,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> look_off,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> look_w,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> look_h, size_t uv) {
        size_t width = f.shape(1);
        if (n < 1 || m < 1 || f.shape(0) != n * m || key.shape(0) != n * m ||
            (width > 0 && normal + 3 > width))
          throw suture::FormatError("upsample: sizes disagree");
        suture::ChartCheck check;
        size_t L = look_off.shape(0);
        if (L && width > 0) {
          if (look_w.shape(0) != L || look_h.shape(0) != L || uv + 2 > width)
            throw suture::FormatError("upsample: chart maps disagree");
          for (size_t l = 0; l < L; ++l) {
            int64_t o = look_off.data()[l], w = look_w.data()[l], h = look_h.data()[l];
            if (o < 0 || w < 0 || h < 0 || o + w * h > int64_t(chart_map.shape(0)))
              throw suture::FormatError("upsample: chart map out of range");
          }
          check = {cluster_chart.data(),
                   cluster_chart.shape(0),
                   chart_map.data(),
                   look_off.data(),
                   look_w.data(),
                   look_h.data(),
                   L,
                   uv};
        }
        size_t total = (2 * n - 1) * (2 * m - 1);
        std::unique_ptr<float[]> cf(new float[total * width]);  // upsample writes every row
        std::unique_ptr<int32_t[]> ck(new int32_t[total * 4]);
        std::vector<int8_t> kinds(total, 2);
        {
          nb::gil_scoped_release release;
          suture::upsample(f.data(), key.data(), n, m, width, normal, force, cf.get(), ck.get(), kinds.data(),
                           check);
        }
        return nb::make_tuple(to_numpy(std::move(cf), {total, width}),
                              to_numpy(std::move(ck), {total, size_t(4)}),
                              to_numpy(std::move(kinds), {total}));
      },
      "f"_a, "key"_a, "n"_a, "m"_a, "normal"_a, "force"_a, "cluster_chart"_a, "chart_map"_a, "look_off"_a,
      "look_w"_a, "look_h"_a, "uv"_a = 0,
      "One I-Render pass from an (n, m) level: (floats, keys, kinds 0 reused / 1 interpolated / 2 to "
      "evaluate); an interpolated UV off its cluster's chart (chart maps per look) is evaluated.");

  using CageV = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  using CageF = nb::ndarray<const int32_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  auto check_cage = [](const CageV &v, const CageF &f) {
    for (size_t i = 0; i < f.shape(0) * 3; ++i)
      if (f.data()[i] < 0 || size_t(f.data()[i]) >= v.shape(0))
        throw suture::FormatError("cage face index out of range");
  };
  m.def(
      "mean_value",
      [check_cage](CageV cv, CageF cf, CageV pts, int threads) {
        check_cage(cv, cf);
        size_t n = pts.shape(0), nv = cv.shape(0);
        std::vector<double> w(n * nv);
        {
          nb::gil_scoped_release release;
          suture::mean_value(cv.data(), nv, cf.data(), cf.shape(0), pts.data(), n, w.data(), threads);
        }
        return to_numpy(std::move(w), {n, nv});
      },
      "cage_vertices"_a, "cage_faces"_a, "points"_a, "threads"_a = 2,
      "Mean value coordinates (n, cage vertices) of points in a closed triangle cage.");
  using GreenKernel = void (*)(const double *, size_t, const int32_t *, size_t, const double *, size_t,
                               double *, double *, int);
  auto green_binding = [check_cage](GreenKernel kernel) {
    return [check_cage, kernel](CageV cv, CageF cf, CageV pts, int threads) {
      check_cage(cv, cf);
      size_t n = pts.shape(0), nv = cv.shape(0), nf = cf.shape(0);
      std::vector<double> phi(n * nv), psi(n * nf);
      {
        nb::gil_scoped_release release;
        kernel(cv.data(), nv, cf.data(), nf, pts.data(), n, phi.data(), psi.data(), threads);
      }
      return std::make_pair(to_numpy(std::move(phi), {n, nv}), to_numpy(std::move(psi), {n, nf}));
    };
  };
  m.def("green_gctriint", green_binding(&suture::green), "cage_vertices"_a, "cage_faces"_a, "points"_a,
        "threads"_a = 2,
        "Green coordinates by Lipman et al.'s GCTriInt (the reference green() is checked against).");
  m.def("green", green_binding(&suture::green_closed), "cage_vertices"_a, "cage_faces"_a, "points"_a,
        "threads"_a = 2,
        "Green coordinates (phi per cage vertex, psi per cage face) of points in a closed, outward cage.");

  m.def(
      "apply_blocks",
      [](nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> w,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> cols,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> rows,
         nb::ndarray<const int64_t, nb::shape<-1, 5>, nb::c_contig, nb::device::cpu> table, CageV src,
         nb::ndarray<double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> out, bool accumulate,
         int threads) {
        size_t nb_ = table.shape(0), m_ = src.shape(0), n_ = out.shape(0);
        for (size_t b = 0; b < nb_; ++b) {
          const int64_t *t = table.data() + 5 * b;
          if (t[0] < 0 || t[1] < 0 || t[2] < 0 || t[3] < 0 || t[4] < 0 ||
              size_t(t[0] + t[1]) > rows.shape(0) || size_t(t[2] + t[3]) > cols.shape(0) ||
              size_t(t[4] + t[1] * t[3]) > w.shape(0))
            throw suture::FormatError("weight block out of range");
        }
        for (size_t i = 0; i < cols.shape(0); ++i)
          if (cols.data()[i] < 0 || size_t(cols.data()[i]) >= m_)
            throw suture::FormatError("block column out of range");
        for (size_t i = 0; i < rows.shape(0); ++i)
          if (rows.data()[i] < 0 || size_t(rows.data()[i]) >= n_)
            throw suture::FormatError("block row out of range");
        nb::gil_scoped_release release;
        suture::apply_blocks(w.data(), cols.data(), rows.data(), table.data(), nb_, src.data(), out.data(),
                             accumulate, threads);
      },
      "weights"_a, "cols"_a, "rows"_a, "table"_a, "src"_a, "out"_a, "accumulate"_a, "threads"_a = 2,
      "out[rows] (+)= dense weight blocks times src[cols]: a *Cages binding's deformation.");
  m.def(
      "add_columns",
      [](nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> w,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> rows,
         nb::ndarray<const int64_t, nb::shape<-1, 5>, nb::c_contig, nb::device::cpu> table,
         nb::ndarray<const int64_t, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> picks,
         nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> vec,
         nb::ndarray<double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> out) {
        size_t np_ = picks.shape(0), nb_ = table.shape(0), n_ = out.shape(0);
        if (vec.shape(0) != np_) throw suture::FormatError("add_columns: one vector per pick");
        for (size_t p = 0; p < np_; ++p) {  // only the picked blocks are checked: the cost of a move
          int64_t b = picks.data()[2 * p], j = picks.data()[2 * p + 1];
          if (b < 0 || size_t(b) >= nb_) throw suture::FormatError("add_columns: block out of range");
          const int64_t *t = table.data() + 5 * b;
          if (t[0] < 0 || t[1] < 0 || t[3] < 0 || t[4] < 0 || j < 0 || j >= t[3] ||
              size_t(t[0] + t[1]) > rows.shape(0) || size_t(t[4] + t[1] * t[3]) > w.shape(0))
            throw suture::FormatError("add_columns: weight block out of range");
          for (int64_t i = 0; i < t[1]; ++i)
            if (rows.data()[t[0] + i] < 0 || size_t(rows.data()[t[0] + i]) >= n_)
              throw suture::FormatError("add_columns: block row out of range");
        }
        nb::gil_scoped_release release;
        suture::add_columns(w.data(), rows.data(), table.data(), picks.data(), np_, vec.data(), out.data());
      },
      "weights"_a, "rows"_a, "table"_a, "picks"_a, "vec"_a, "out"_a,
      "out[rows] += weight-block columns times one vector each: the points' change when sources move.");
  m.def(
      "sew_sample",
      [](nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu> tex, int wrap_s, int wrap_t,
         nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> cell_start,
         nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> cell_count,
         nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> quadrants,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> entries,
         nb::ndarray<const double, nb::shape<-1, 2, 3, 2>, nb::c_contig, nb::device::cpu> pos,
         nb::ndarray<const int64_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> texel,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> pair,
         nb::ndarray<const double, nb::shape<-1, 2, 2, 3>, nb::c_contig, nb::device::cpu> to_twin,
         nb::ndarray<const double, nb::shape<-1, 2, 4>, nb::c_contig, nb::device::cpu> segment,
         nb::ndarray<const double, nb::shape<-1, 2, 2, 2>, nb::c_contig, nb::device::cpu> frame,
         nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> chart,
         nb::ndarray<const int32_t, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> pair_chart, double band,
         nb::ndarray<const double, nb::shape<-1, 3, 2>, nb::c_contig, nb::device::cpu> ns_pos,
         nb::ndarray<const int32_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> ns_tri,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> ns_start,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> ns_texel,
         nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> ns_weight,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> ns_frame,
         nb::ndarray<const double, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> uv, bool tangent,
         int threads, bool explain) -> nb::object {
        int h = int(tex.shape(0)), w = int(tex.shape(1)), c = int(tex.shape(2));
        if (c < 1 || c > 16) throw suture::FormatError("texture must have 1 to 16 channels");
        size_t cells = size_t(h + 1) * size_t(w + 1), T = pos.shape(0), E = to_twin.shape(0);
        if (cell_start.shape(0) != size_t(h + 1) || cell_start.shape(1) != size_t(w + 1) ||
            cell_count.shape(0) != size_t(h + 1) || cell_count.shape(1) != size_t(w + 1) ||
            quadrants.shape(0) != size_t(h + 1) || quadrants.shape(1) != size_t(w + 1))
          throw suture::FormatError("sewing cells do not match the texture size");
        if (texel.shape(0) != T || pair.shape(0) != T || segment.shape(0) != E || frame.shape(0) != E ||
            pair_chart.shape(0) != E)
          throw suture::FormatError("sewing triangle arrays disagree in length");
        if (chart.shape(0) != size_t(h) || chart.shape(1) != size_t(w))
          throw suture::FormatError("sewing chart map does not match the texture size");
        for (size_t i = 0; i < cells; ++i) {
          int64_t a = cell_start.data()[i], k = cell_count.data()[i];
          if (k < 0 || (k > 0 && (a < 0 || size_t(a + k) > entries.shape(0))))
            throw suture::FormatError("sewing cell list out of range");
        }
        size_t M = ns_pos.shape(0), V = ns_start.shape(0) ? ns_start.shape(0) - 1 : 0, R = ns_texel.shape(0);
        if (ns_tri.shape(0) != M || ns_start.shape(0) < 1 || ns_weight.shape(0) != R ||
            ns_frame.shape(0) != R)
          throw suture::FormatError("non-shared triangle arrays disagree in length");
        if (ns_start.data()[0] != 0 || size_t(ns_start.data()[V]) != R)
          throw suture::FormatError("non-shared vertex rows out of range");
        for (size_t v = 0; v < V; ++v)
          if (ns_start.data()[v + 1] < ns_start.data()[v])
            throw suture::FormatError("non-shared vertex rows out of range");
        for (size_t i = 0; i < 3 * M; ++i)
          if (ns_tri.data()[i] < 0 || size_t(ns_tri.data()[i]) >= V)
            throw suture::FormatError("non-shared triangle vertex out of range");
        for (size_t r = 0; r < R; ++r) {
          if (ns_texel.data()[r] < 0 || ns_texel.data()[r] >= int64_t(w) * h)
            throw suture::FormatError("non-shared texel out of range");
          if (ns_frame.data()[r] < -1 || ns_frame.data()[r] >= int64_t(2 * E))
            throw suture::FormatError("non-shared frame out of range");
        }
        for (size_t i = 0; i < entries.shape(0); ++i) {
          int32_t e = entries.data()[i];
          if (e >= 0 ? size_t(e >> 1) >= T + M : (e == INT32_MIN || size_t(-(e + 1) >> 1) >= E))
            throw suture::FormatError("sewing entry out of range");
        }
        for (size_t i = 0; i < T; ++i) {
          if (pair.data()[i] < 0 || size_t(pair.data()[i]) >= E)
            throw suture::FormatError("sewing pair out of range");
          for (int m = 0; m < 3; ++m) {
            int64_t raw = texel.data()[3 * i + size_t(m)];
            if (raw < 0 || (raw & 0x7fffffff) >= int64_t(w) * h)
              throw suture::FormatError("sewing texel out of range");
          }
        }
        suture::SewingView s{w,
                             h,
                             cell_start.data(),
                             cell_count.data(),
                             quadrants.data(),
                             entries.data(),
                             pos.data(),
                             texel.data(),
                             pair.data(),
                             to_twin.data(),
                             segment.data(),
                             frame.data(),
                             chart.data(),
                             pair_chart.data(),
                             band,
                             int64_t(T),
                             ns_pos.data(),
                             ns_tri.data(),
                             ns_start.data(),
                             ns_texel.data(),
                             ns_weight.data(),
                             ns_frame.data()};
        size_t n = uv.shape(0);
        std::vector<float> out(n * size_t(c));
        std::vector<uint8_t> how(explain ? n : 0);
        {
          nb::gil_scoped_release release;
          suture::sew_sample(tex.data(), c, wrap_s, wrap_t, s, uv.data(), n, out.data(), tangent, threads,
                             explain ? how.data() : nullptr);
        }
        nb::object values = nb::cast(to_numpy(std::move(out), {n, size_t(c)}));
        if (!explain) return values;
        return nb::make_tuple(values, to_numpy(std::move(how), {n}));
      },
      "texture"_a, "wrap_s"_a, "wrap_t"_a, "cell_start"_a, "cell_count"_a, "quadrants"_a, "entries"_a,
      "pos"_a, "texel"_a, "pair"_a, "to_twin"_a, "segment"_a, "frame"_a, "chart"_a, "pair_chart"_a, "band"_a,
      "ns_pos"_a, "ns_tri"_a, "ns_start"_a, "ns_texel"_a, "ns_weight"_a, "ns_frame"_a, "uv"_a,
      "tangent"_a = false, "threads"_a = 2, "explain"_a = false,
      "Sewing the Seams' filter (Algorithm 1) of a texture at st points.");
  m.def(
      "sew_cells",
      [](nb::ndarray<const double, nb::shape<-1, 2, 3, 2>, nb::c_contig, nb::device::cpu> pos,
         nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> pair, int w, int h,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> known, int64_t n_inst) {
        size_t T = pos.shape(0);
        if (pair.shape(0) != T) throw suture::FormatError("sewing triangle arrays disagree in length");
        if (w < 1 || h < 1 || n_inst < 1) throw suture::FormatError("bad sewing table size");
        std::vector<int64_t> cells;
        std::vector<uint8_t> bits;
        std::vector<int32_t> entries;
        {
          nb::gil_scoped_release release;
          suture::sew_cells(pos.data(), pair.data(), T, w, h, known.data(), known.shape(0), n_inst, cells,
                            bits, entries);
        }
        size_t n = cells.size();
        return nb::make_tuple(to_numpy(std::move(cells), {n}), to_numpy(std::move(bits), {n}),
                              to_numpy(std::move(entries), {n}));
      },
      "pos"_a, "pair"_a, "width"_a, "height"_a, "known"_a, "n_inst"_a,
      "The cells each sewing triangle copy overlaps (where its seam instance is listed), with quadrant "
      "bits.");
  m.def(
      "bilinear",
      [](nb::ndarray<nb::ndim<3>, nb::c_contig, nb::device::cpu> tex,
         nb::ndarray<const double, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> uv, int wrap_s,
         int wrap_t, int threads) {
        int64_t h = int64_t(tex.shape(0)), w = int64_t(tex.shape(1)), c = int64_t(tex.shape(2));
        if (h < 1 || w < 1 || c < 1) throw suture::FormatError("bilinear: empty texture");
        if (wrap_s < 0 || wrap_s > 2 || wrap_t < 0 || wrap_t > 2)
          throw suture::FormatError("bilinear: bad wrap");
        size_t n = uv.shape(0);
        std::unique_ptr<double[]> out(new double[n * size_t(c)]);
        bool f32 = tex.dtype() == nb::dtype<float>(), f64 = tex.dtype() == nb::dtype<double>();
        if (!f32 && !f64) throw suture::FormatError("bilinear: texture must be float32 or float64");
        {
          nb::gil_scoped_release release;
          if (f32)
            suture::bilinear(static_cast<const float *>(tex.data()), h, w, c, uv.data(), n,
                             suture::Wrap(wrap_s), suture::Wrap(wrap_t), out.get(), threads);
          else
            suture::bilinear(static_cast<const double *>(tex.data()), h, w, c, uv.data(), n,
                             suture::Wrap(wrap_s), suture::Wrap(wrap_t), out.get(), threads);
        }
        return to_numpy(std::move(out), {n, size_t(c)});
      },
      "texture"_a, "uv"_a, "wrap_s"_a, "wrap_t"_a, "threads"_a = 2,
      "Bilinear lookups of an (H, W, C) texture at st points (0 repeat, 1 clamp, 2 mirror).");
  m.def(
      "lambert",
      [](nb::ndarray<float, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu> out,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> hit,
         nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu> albedo,
         nb::ndarray<const float, nb::shape<-1, 3>, nb::device::cpu> color,
         nb::ndarray<const float, nb::shape<-1, 3>, nb::device::cpu> pos,
         nb::ndarray<const float, nb::shape<-1, 3>, nb::device::cpu> normal,
         nb::ndarray<const float, nb::ndim<1>, nb::device::cpu> ao,
         nb::ndarray<const float, nb::ndim<1>, nb::device::cpu> shadow, std::array<double, 3> light,
         double ambient, double key, int threads) {
        size_t n = out.shape(0), m = hit.shape(0);
        if (albedo.shape(0) != m) throw suture::FormatError("lambert: albedo rows disagree");
        if (color.shape(0) != n || pos.shape(0) != n || normal.shape(0) != n || ao.shape(0) != n ||
            shadow.shape(0) != n)
          throw suture::FormatError("lambert: record fields disagree in length");
        for (size_t k = 0; k < m; ++k)
          if (hit.data()[k] < 0 || size_t(hit.data()[k]) >= n)
            throw suture::FormatError("lambert: row out of range");
        auto field = [](auto &a, bool matrix) {
          return suture::Field{a.data(), int64_t(a.stride(0)), matrix ? int64_t(a.stride(1)) : 0};
        };
        suture::Field fc = field(color, true), fp = field(pos, true), fn = field(normal, true);
        suture::Field fa = field(ao, false), fs = field(shadow, false);
        {
          nb::gil_scoped_release release;
          suture::lambert(m, hit.data(), albedo.data(), fc, fp, fn, fa, fs, light.data(), ambient, key,
                          out.data(), threads);
        }
      },
      "out"_a, "hit"_a, "albedo"_a, "color"_a, "pos"_a, "normal"_a, "ao"_a, "shadow"_a, "light"_a,
      "ambient"_a, "key"_a, "threads"_a = 2,
      "Lambert shading of the record rows `hit` into `out` (strided record fields read in place).");
  m.def(
      "points_covered",
      [](nb::ndarray<const double, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> pts,
         nb::ndarray<const double, nb::shape<-1, 3, 2>, nb::c_contig, nb::device::cpu> corners,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> lo,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> hi, double eps) {
        size_t n = pts.shape(0);
        int64_t T = int64_t(corners.shape(0));
        if (lo.shape(0) != n || hi.shape(0) != n)
          throw suture::FormatError("covered: arrays disagree in length");
        for (size_t q = 0; q < n; ++q)
          if (lo.data()[q] < 0 || hi.data()[q] < lo.data()[q] || hi.data()[q] > T)
            throw suture::FormatError("covered: triangle range out of bounds");
        std::unique_ptr<uint8_t[]> out(new uint8_t[n]);
        {
          nb::gil_scoped_release release;
          suture::points_covered(pts.data(), n, corners.data(), lo.data(), hi.data(), eps, out.get());
        }
        return to_numpy(std::move(out), {n});
      },
      "points"_a, "corners"_a, "lo"_a, "hi"_a, "eps"_a,
      "Whether each point lies inside one of the triangles lo[q] .. hi[q], farther than eps from their "
      "edges.");
  m.def(
      "texel_paths",
      [](nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> start,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> goal,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> allowed,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> allowed_at,
         nb::ndarray<const double, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> line,
         nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> line_at, int64_t width,
         bool diagonal, int threads) {
        size_t G = start.shape(0);
        if (width < 1) throw suture::FormatError("bad texel path width");
        if (goal.shape(0) != G || allowed_at.shape(0) != G + 1 || line_at.shape(0) != G + 1)
          throw suture::FormatError("texel path arrays disagree in length");
        auto check = [G](const int64_t *at, size_t total, const char *what) {
          if (at[0] != 0 || size_t(at[G]) != total) throw suture::FormatError(what);
          for (size_t g = 0; g < G; ++g)
            if (at[g + 1] < at[g]) throw suture::FormatError(what);
        };
        check(allowed_at.data(), allowed.shape(0), "texel path allowed offsets out of range");
        check(line_at.data(), line.shape(0), "texel path line offsets out of range");
        for (size_t k = 0; k < 2 * line.shape(0); ++k)
          if (!std::isfinite(line.data()[k])) throw suture::FormatError("texel path line is not finite");
        auto texel_ok = [](int64_t t) { return t >= 0 && t < (int64_t(1) << 48); };
        for (size_t g = 0; g < G; ++g)
          if (!texel_ok(start.data()[g]) || !texel_ok(goal.data()[g]))
            throw suture::FormatError("texel path end out of range");
        for (size_t k = 0; k < allowed.shape(0); ++k)
          if (!texel_ok(allowed.data()[k])) throw suture::FormatError("texel path texel out of range");
        std::vector<int64_t> paths, path_at;
        {
          nb::gil_scoped_release release;
          suture::texel_paths(G, start.data(), goal.data(), allowed.data(), allowed_at.data(), line.data(),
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
      "seam_cells",
      [](nb::ndarray<const double, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu> seg,
         nb::ndarray<const double, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu> third,
         nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> chart, double band) {
        size_t n = seg.shape(0);
        if (third.shape(0) != n) throw suture::FormatError("seam instance arrays disagree in length");
        if (n > size_t(INT32_MAX)) throw suture::FormatError("too many seam instances");
        int h = int(chart.shape(0)), w = int(chart.shape(1));
        if (w < 1 || h < 1) throw suture::FormatError("bad chart map size");
        for (size_t k = 0; k < 4 * n; ++k)
          if (!std::isfinite(seg.data()[k])) throw suture::FormatError("seam segment is not finite");
        std::vector<int64_t> cells;
        std::vector<int32_t> inst;
        {
          nb::gil_scoped_release release;
          suture::seam_cells(seg.data(), third.data(), n, chart.data(), w, h, band, cells, inst);
        }
        size_t m = cells.size();
        return nb::make_tuple(to_numpy(std::move(cells), {m}), to_numpy(std::move(inst), {m}));
      },
      "segments"_a, "thirds"_a, "chart"_a, "band"_a,
      "The cells listing each seam instance (near it, on its face's side, not where bilinear is exact).");
  m.def("weld", &weld_points<float>, "points"_a);
  m.def("weld", &weld_points<double>, "points"_a,
        "Welds rows by exact value: (first occurrence indices, inverse map).");
}
