// Bounds-checked decoding of glTF accessors into tightly packed arrays.
#pragma once
#include <tiny_gltf.h>

#include <cstdint>
#include <vector>

namespace suture {

int component_count(int type);
int component_size(int component_type);

// Decodes accessor `index` as float32 (normalized integers are mapped to
// [-1, 1] / [0, 1] per the glTF spec; plain integers are converted).
// Throws FormatError naming the accessor on any out-of-range reference.
std::vector<float> decode_float(const tinygltf::Model &m, int index, int *ncomp, size_t *count);

// When accessor `index` is tightly packed, aligned data of component type
// `want` (FLOAT or UNSIGNED_INT, no sparse part), returns a pointer into the
// model's buffer after the same bounds checks as decoding; otherwise nullptr.
const void *packed_view(const tinygltf::Model &m, int index, int want, int *ncomp, size_t *count);

// Decodes accessor `index` as unsigned indices (SCALAR, unsigned byte/short/int).
std::vector<uint32_t> decode_indices(const tinygltf::Model &m, int index, size_t *count);

}  // namespace suture
