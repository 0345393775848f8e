// What the Python bindings of the native core (suture._native) share: the per-stage binding functions
// module.cpp calls, the array types they take and return, and the bound checks every binding makes
// before a kernel reads its input (malformed input raises FormatError, it never reads out of bounds).
#pragma once
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <initializer_list>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

#include "errors.hpp"

namespace suture {

namespace nb = nanobind;

// One function per pipeline stage that calls the bindings (bind_<stage>.cpp); kernels several stages
// use are in bind_core.
void bind_core(nb::module_ &m);     // rasterize, bilinear, weld
void bind_io(nb::module_ &m);       // Document, load_gltf, load_gltf_text, write_gltf
void bind_seams(nb::module_ &m);    // SewingTable, sew_sample, sew_cells, seam_cells, texel_paths, ...
void bind_cages(nb::module_ &m);    // mean_value, green, green_gctriint, apply_blocks, add_columns
void bind_render(nb::module_ &m);   // EmbreeRays, ao_rays, light_rays, upsample, lambert
void bind_cluster(nb::module_ &m);  // row_entropy, js_pairs

// A numpy array returned to Python.
template <typename T>
using Array = nb::ndarray<nb::numpy, T>;

// A C-contiguous CPU array argument of T (Shape: nb::ndim<k> or nb::shape<...>), read-only ...
template <typename T, typename Shape = nb::ndim<1>>
using In = nb::ndarray<const T, Shape, nb::c_contig, nb::device::cpu>;
// ... or a caller's buffer the kernel writes.
template <typename T, typename Shape = nb::ndim<1>>
using Out = nb::ndarray<T, Shape, nb::c_contig, nb::device::cpu>;

// A vector handed to numpy without a copy.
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

// A zeroed buffer from calloc: a large one is fresh pages of the system's, each first touched (faulted in)
// only when a kernel writes it, so rows a kernel leaves at zero cost nothing.
struct FreeDeleter {
  void operator()(void *p) const noexcept { std::free(p); }
};
template <typename T>
using Zeroed = std::unique_ptr<T[], FreeDeleter>;
template <typename T>
Zeroed<T> zeroed(size_t n) {
  static_assert(std::is_trivial_v<T>);
  void *p = std::calloc(std::max<size_t>(n, 1), sizeof(T));
  if (!p) throw std::bad_alloc();
  return Zeroed<T>(static_cast<T *>(p));
}
template <typename T>
Array<T> to_numpy(Zeroed<T> &&v, std::initializer_list<size_t> shape) {
  T *data = v.release();
  nb::capsule owner(data, [](void *p) noexcept { std::free(p); });
  return Array<T>(data, shape, owner);
}

// FormatError(what) unless ok.
inline void require(bool ok, const char *what) {
  if (!ok) throw FormatError(what);
}

// Every array has n rows (shape(0)).
template <typename... A>
void check_rows(size_t n, const char *what, const A &...arrays) {
  require(((arrays.shape(0) == n) && ...), what);
}

// Every index[0 .. count) lies in [0, limit).
template <typename I>
void check_index_range(const I *index, size_t count, size_t limit, const char *what) {
  static_assert(std::is_signed_v<I>, "an unsigned index has no negative values to refuse");
  for (size_t i = 0; i < count; ++i)
    if (index[i] < 0 || size_t(index[i]) >= limit) throw FormatError(what);
}

// CSR offsets at[0 .. groups] of `groups` runs of `total` rows: at[0] == 0, at[groups] == total and
// non-decreasing (the caller has checked that `at` holds groups + 1 values).
template <typename I>
void check_offsets(const I *at, size_t groups, size_t total, const char *what) {
  if (at[0] != 0 || size_t(at[groups]) != total) throw FormatError(what);
  for (size_t g = 0; g < groups; ++g)
    if (at[g + 1] < at[g]) throw FormatError(what);
}

// Every v[0 .. count) is finite.
inline void check_finite(const double *v, size_t count, const char *what) {
  for (size_t k = 0; k < count; ++k)
    if (!std::isfinite(v[k])) throw FormatError(what);
}

}  // namespace suture
