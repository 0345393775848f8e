#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <new>

#include "errors.hpp"
#include "gltf_io.hpp"

namespace suture {
namespace {

struct FsContext {
  std::string base;  // realpath of the input's folder, with a trailing '/'
  bool allow_external;
  std::string refused;
};

std::string real_path(const std::string &p) {
  char buf[PATH_MAX];
  if (!realpath(p.c_str(), buf)) return std::string();
  return std::string(buf);
}

bool inside(FsContext *ctx, const std::string &path) {
  if (ctx->allow_external) return true;
  std::string r = real_path(path);
  if (r.empty()) return true;  // missing files are reported as missing, not as escaping
  if (r.compare(0, ctx->base.size(), ctx->base) == 0) return true;
  ctx->refused = path;
  return false;
}

bool file_exists(const std::string &path, void *user) {
  auto *ctx = static_cast<FsContext *>(user);
  if (!inside(ctx, path)) return false;
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string expand_path(const std::string &path, void *) { return path; }

bool read_file(std::vector<unsigned char> *out, std::string *err, const std::string &path, void *user) {
  auto *ctx = static_cast<FsContext *>(user);
  if (!inside(ctx, path)) {
    if (err) *err += "refusing to read '" + path + "' outside the input's folder (use --allow-external)\n";
    return false;
  }
  FILE *f = std::fopen(path.c_str(), "rb");
  if (!f) {
    if (err) *err += "cannot open '" + path + "'\n";
    return false;
  }
  struct stat st;
  if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
    std::fclose(f);
    if (err) *err += "not a regular file '" + path + "'\n";
    return false;
  }
  out->resize(size_t(st.st_size));
  size_t got = out->empty() ? 0 : std::fread(out->data(), 1, out->size(), f);
  std::fclose(f);
  if (got != out->size()) {
    if (err) *err += "short read of '" + path + "'\n";
    return false;
  }
  return true;
}

bool refuse_write(std::string *err, const std::string &, const std::vector<unsigned char> &, void *) {
  if (err) *err += "the loader does not write files\n";
  return false;
}

// Keeps encoded image bytes as they are: suture copies textures, never re-encodes.
bool keep_image_bytes(tinygltf::Image *image, const int, std::string *, std::string *, int, int,
                      const unsigned char *bytes, int size, void *) {
  if (size < 0) return false;
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  image->width = image->height = -1;
  return true;
}

std::string first_line(const std::string &s) {
  std::string t = s;
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  size_t nl = t.find('\n');
  return nl == std::string::npos ? t : t.substr(0, nl);
}

}  // namespace

namespace {

std::unique_ptr<Document> run_loader(const std::string &base, bool allow_external, const std::string *text,
                                     const std::string &path, bool binary) {
  FsContext ctx;
  ctx.base = base;
  ctx.allow_external = allow_external;

  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks({&file_exists, &expand_path, &read_file, &refuse_write, &ctx});
  loader.SetImageLoader(&keep_image_bytes, nullptr);
  loader.SetStoreOriginalJSONForExtrasAndExtensions(false);

  auto doc = std::make_unique<Document>();
  std::string err, warn;
  bool ok = false;
  // tinygltf reports most faults through err, but some inputs reach a throwing std::vector::at or
  // std::stoi in it: those are the file's faults too
  auto guarded = [](auto &&load) -> bool {
    try {
      return load();
    } catch (const std::bad_alloc &) {
      throw;
    } catch (const std::exception &e) {
      throw FormatError(std::string("the glTF loader failed on the file (") + e.what() + ")");
    }
  };
  if (binary && !text) {
    // Map the GLB instead of copying it: tinygltf copies the BIN chunk out itself.
    int fd = ::open(path.c_str(), O_RDONLY);
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0) {
      if (fd >= 0) ::close(fd);
      throw FormatError("cannot open file");
    }
    if (st.st_size <= 0 || uint64_t(st.st_size) > 0xffffffffu) {
      ::close(fd);
      throw FormatError(st.st_size <= 0 ? "file is empty" : "GLB larger than 4 GiB");
    }
    void *map = mmap(nullptr, size_t(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
    ::close(fd);
    if (map == MAP_FAILED) throw FormatError("cannot map file");
    struct Unmap {
      void *at;
      size_t size;
      ~Unmap() { munmap(at, size); }
    } unmap{map, size_t(st.st_size)};
    ok = guarded([&] {
      return loader.LoadBinaryFromMemory(&doc->model, &err, &warn, static_cast<const unsigned char *>(map),
                                         static_cast<unsigned int>(st.st_size), base);
    });
  } else if (text) {
    ok = guarded([&] {
      return loader.LoadASCIIFromString(&doc->model, &err, &warn, text->data(),
                                        static_cast<unsigned int>(text->size()), base);
    });
  } else {
    ok = guarded([&] {
      return binary ? loader.LoadBinaryFromFile(&doc->model, &err, &warn, path)
                    : loader.LoadASCIIFromFile(&doc->model, &err, &warn, path);
    });
  }
  if (!ctx.refused.empty())
    throw FormatError("URI escapes the input's folder: " + ctx.refused + " (use --allow-external)");
  if (!ok) throw FormatError(first_line(err.empty() ? warn : err));
  doc->warnings = warn;
  return doc;
}

}  // namespace

std::unique_ptr<Document> load_gltf(const std::string &path, bool binary, bool allow_external) {
  std::string real = real_path(path);
  if (real.empty()) throw FormatError("cannot open file");
  return run_loader(real.substr(0, real.rfind('/') + 1), allow_external, nullptr, path, binary);
}

std::unique_ptr<Document> load_gltf_text(const std::string &json, const std::string &base_dir,
                                         bool allow_external) {
  std::string real = real_path(base_dir);
  if (real.empty()) throw FormatError("cannot open folder " + base_dir);
  if (json.size() > 0xffffffffu) throw FormatError("JSON document too large");
  return run_loader(real + "/", allow_external, &json, "", false);
}

}  // namespace suture
