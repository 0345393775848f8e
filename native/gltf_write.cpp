#include "errors.hpp"
#include "gltf_io.hpp"

namespace suture {
namespace {

struct MemoryBuffer {
  const unsigned char *bin;
  size_t size;
  std::string uri;
};

bool serve_exists(const std::string &path, void *user) {
  auto *mb = static_cast<MemoryBuffer *>(user);
  return path == mb->uri;
}

std::string expand_path(const std::string &path, void *) { return path; }

bool serve_read(std::vector<unsigned char> *out, std::string *err, const std::string &path, void *user) {
  auto *mb = static_cast<MemoryBuffer *>(user);
  if (path != mb->uri) {
    if (err) *err += "unexpected external reference '" + path + "'\n";
    return false;
  }
  out->assign(mb->bin, mb->bin + mb->size);
  return true;
}

bool no_write(std::string *err, const std::string &, const std::vector<unsigned char> &, void *) {
  if (err) *err += "unexpected write\n";
  return false;
}

bool skip_image(tinygltf::Image *, const int, std::string *, std::string *, int, int, const unsigned char *,
                int, void *) {
  return true;
}

// Returning false keeps each image's uri; suture copies the files itself.
bool keep_uri(const std::string *, const std::string *, const tinygltf::Image *, bool, std::string *,
              void *) {
  return false;
}

}  // namespace

void write_gltf(const std::string &json, const unsigned char *bin, size_t bin_size,
                const std::string &bin_uri, const std::string &out_path, bool binary) {
  MemoryBuffer mb{bin, bin_size, bin_uri};
  tinygltf::TinyGLTF io;
  io.SetFsCallbacks({&serve_exists, &expand_path, &serve_read, &no_write, &mb});
  io.SetImageLoader(&skip_image, nullptr);
  io.SetImageWriter(&keep_uri, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  if (!io.LoadASCIIFromString(&model, &err, &warn, json.data(), static_cast<unsigned int>(json.size()), ""))
    throw FormatError("internal: generated glTF did not parse: " + err);
  if (binary && !model.buffers.empty()) model.buffers[0].uri.clear();
  if (!io.WriteGltfSceneToFile(&model, out_path, false, false, !binary, binary))
    throw FormatError("cannot write " + out_path);
}

}  // namespace suture
