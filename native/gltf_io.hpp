// glTF 2.0 / GLB reading and writing through Debian's tinygltf.
#pragma once
#include <tiny_gltf.h>

#include <memory>
#include <string>
#include <vector>

namespace suture {

struct Document {
  tinygltf::Model model;
  std::string warnings;
};

// Loads a .gltf or .glb file. External files (buffers, images) must lie in the
// file's folder unless allow_external is set. Throws FormatError.
std::unique_ptr<Document> load_gltf(const std::string &path, bool binary, bool allow_external);

// Loads a glTF JSON document given as text; external files resolve against base_dir.
std::unique_ptr<Document> load_gltf_text(const std::string &json, const std::string &base_dir,
                                         bool allow_external);

// Writes `json` (a complete glTF document whose buffer 0 has uri `bin_uri`,
// served from the bin_size bytes at `bin`) to `out_path` as .glb (binary) or .gltf + .bin.
void write_gltf(const std::string &json, const unsigned char *bin, size_t bin_size,
                const std::string &bin_uri, const std::string &out_path, bool binary);

}  // namespace suture
