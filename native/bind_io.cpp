// Bindings of glTF I/O (ingest, export): the loaded Document and its accessor decoding, and writing.
#include <nanobind/stl/string.h>
#include <nanobind/stl/unique_ptr.h>

#include <string>
#include <vector>

#include "accessor.hpp"
#include "bindings.hpp"
#include "gltf_io.hpp"

namespace suture {

using namespace nb::literals;

void bind_io(nb::module_ &m) {
  nb::class_<Document>(m, "Document")
      .def_prop_ro("warnings", [](const Document &d) { return d.warnings; })
      .def_prop_ro("accessor_count", [](const Document &d) { return d.model.accessors.size(); })
      .def(
          "accessor_float",
          [](const Document &d, int index) -> nb::object {
            int ncomp = 0;
            size_t n = 0;
            if (const void *p = packed_view(d.model, index, TINYGLTF_COMPONENT_TYPE_FLOAT, &ncomp, &n))
              return nb::cast(nb::ndarray<nb::numpy, const float>(p, {n, size_t(ncomp)}, nb::find(&d)));
            size_t count = 0;
            std::vector<float> v;
            {
              nb::gil_scoped_release release;
              v = decode_float(d.model, index, &ncomp, &count);
            }
            return nb::cast(to_numpy(std::move(v), {count, size_t(ncomp)}));
          },
          "index"_a,
          "Accessor `index` as a (count, components) float32 array (a read-only view of the buffer when "
          "the data is packed float32, else decoded).")
      .def(
          "accessor_indices",
          [](const Document &d, int index) -> nb::object {
            int one = 0;
            size_t n = 0;
            if (const void *p = packed_view(d.model, index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, &one, &n))
              return nb::cast(nb::ndarray<nb::numpy, const uint32_t>(p, {n}, nb::find(&d)));
            size_t count = 0;
            std::vector<uint32_t> v;
            {
              nb::gil_scoped_release release;
              v = decode_indices(d.model, index, &count);
            }
            return nb::cast(to_numpy(std::move(v), {count}));
          },
          "index"_a, "Index accessor `index` as a (count,) uint32 array (a read-only view when packed).")
      .def(
          "image_bytes",
          [](const Document &d, int index) {
            if (index < 0 || size_t(index) >= d.model.images.size())
              throw FormatError("image " + std::to_string(index) + " does not exist");
            const auto &img = d.model.images[size_t(index)].image;
            return nb::bytes(reinterpret_cast<const char *>(img.data()), img.size());
          },
          "index"_a, "The encoded bytes of image `index` as stored in the file.");

  m.def(
      "load_gltf",
      [](const std::string &path, bool binary, bool allow_external) {
        nb::gil_scoped_release release;
        return load_gltf(path, binary, allow_external);
      },
      "path"_a, "binary"_a, "allow_external"_a = false);

  m.def(
      "load_gltf_text",
      [](const std::string &json, const std::string &base_dir, bool allow_external) {
        nb::gil_scoped_release release;
        return load_gltf_text(json, base_dir, allow_external);
      },
      "json"_a, "base_dir"_a, "allow_external"_a = false);

  m.def(
      "write_gltf",
      [](const std::string &json, nb::bytes bin, const std::string &bin_uri, const std::string &out_path,
         bool binary) {
        // read in place without the GIL: bytes are immutable and ``bin`` holds them for the call
        const auto *p = static_cast<const unsigned char *>(bin.data());
        const size_t n = bin.size();
        nb::gil_scoped_release release;
        write_gltf(json, p, n, bin_uri, out_path, binary);
      },
      "json"_a, "bin"_a, "bin_uri"_a, "out_path"_a, "binary"_a);
}

}  // namespace suture
