#include "accessor.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "errors.hpp"

namespace suture {
namespace {

constexpr uint64_t kMaxElements = uint64_t(1) << 31;

[[noreturn]] void fail(int index, const std::string &what) {
  throw FormatError("accessor " + std::to_string(index) + ": " + what);
}

// Returns the bytes of buffer view `view` after checking it lies in its buffer.
const unsigned char *view_bytes(const tinygltf::Model &m, int acc, int view, uint64_t *length,
                                uint64_t *stride) {
  if (view < 0 || size_t(view) >= m.bufferViews.size())
    fail(acc, "bufferView " + std::to_string(view) + " does not exist");
  const tinygltf::BufferView &bv = m.bufferViews[size_t(view)];
  if (bv.buffer < 0 || size_t(bv.buffer) >= m.buffers.size())
    fail(acc,
         "bufferView " + std::to_string(view) + " references missing buffer " + std::to_string(bv.buffer));
  const tinygltf::Buffer &buf = m.buffers[size_t(bv.buffer)];
  uint64_t off = bv.byteOffset, len = bv.byteLength;
  if (off > buf.data.size() || len > buf.data.size() - off)
    fail(acc, "bufferView " + std::to_string(view) + " (offset " + std::to_string(off) + ", length " +
                  std::to_string(len) + ") exceeds buffer " + std::to_string(bv.buffer) + " of " +
                  std::to_string(buf.data.size()) + " bytes");
  *length = len;
  *stride = bv.byteStride;
  return buf.data.data() + off;
}

template <typename T>
double read_as(const unsigned char *p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return double(v);
}

double read_component(const unsigned char *p, int ctype, bool normalized) {
  switch (ctype) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      double v = read_as<int8_t>(p);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      double v = read_as<uint8_t>(p);
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      double v = read_as<int16_t>(p);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      double v = read_as<uint16_t>(p);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return read_as<uint32_t>(p);
    case TINYGLTF_COMPONENT_TYPE_INT:
      return read_as<int32_t>(p);
    default:
      return read_as<float>(p);
  }
}

// Checks that `count` elements of `elem` bytes at `stride` starting at
// `offset` fit in `length` bytes, without overflow for any field values.
void check_span(int acc, const char *what, uint64_t offset, uint64_t count, uint64_t elem, uint64_t stride,
                uint64_t length) {
  if (count == 0) return;
  if (count > kMaxElements) fail(acc, std::string(what) + " count is too large");
  if (offset > length || elem > length - offset ||
      (count > 1 && stride > (length - offset - elem) / (count - 1))) {
    std::string need = stride <= (uint64_t(1) << 32) && offset <= (uint64_t(1) << 32)
                           ? std::to_string(offset + stride * (count - 1) + elem)
                           : std::string("more");
    fail(acc,
         std::string(what) + " reads " + need + " bytes but its bufferView holds " + std::to_string(length));
  }
}

struct Layout {
  int ncomp;
  int csize;
  uint64_t elem;
};

Layout layout_of(const tinygltf::Accessor &a, int index) {
  Layout l{component_count(a.type), component_size(a.componentType), 0};
  if (l.ncomp <= 0) fail(index, "unknown type " + std::to_string(a.type));
  if (l.csize <= 0) fail(index, "unknown componentType " + std::to_string(a.componentType));
  if ((a.type == TINYGLTF_TYPE_MAT2 || a.type == TINYGLTF_TYPE_MAT3) && l.csize < 4)
    fail(index, "padded byte/short matrices are not supported");
  l.elem = uint64_t(l.ncomp) * uint64_t(l.csize);
  return l;
}

const tinygltf::Accessor &get(const tinygltf::Model &m, int index) {
  if (index < 0 || size_t(index) >= m.accessors.size())
    throw FormatError("accessor " + std::to_string(index) + " does not exist (" +
                      std::to_string(m.accessors.size()) + " accessors)");
  return m.accessors[size_t(index)];
}

// Where an accessor's bytes are, every span checked against its bufferView: nothing is read or
// allocated before this has passed.
struct Spans {
  const unsigned char *base = nullptr;  // dense data (nullptr: zeros)
  uint64_t stride = 0;
  const unsigned char *sparse_indices = nullptr, *sparse_values = nullptr;
  int isize = 0;
};

Spans check_spans(const tinygltf::Model &m, int index, const tinygltf::Accessor &a, const Layout &l) {
  Spans s;
  if (a.count > kMaxElements) fail(index, "count is too large");
  if (a.bufferView >= 0) {
    uint64_t length, stride;
    s.base = view_bytes(m, index, a.bufferView, &length, &stride);
    if (stride == 0) stride = l.elem;
    if (stride < l.elem) fail(index, "byteStride " + std::to_string(stride) + " is smaller than the element");
    check_span(index, "data", a.byteOffset, a.count, l.elem, stride, length);
    s.base += a.byteOffset;
    s.stride = stride;
  }
  if (!a.sparse.isSparse) return s;
  const auto &sp = a.sparse;
  if (sp.count <= 0 || uint64_t(sp.count) > a.count)
    fail(index, "sparse count " + std::to_string(sp.count) + " is out of range");
  if (sp.indices.byteOffset < 0 || sp.values.byteOffset < 0) fail(index, "negative sparse byteOffset");
  s.isize = component_size(sp.indices.componentType);
  if (sp.indices.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
      sp.indices.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      sp.indices.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    fail(index, "sparse indices must be unsigned integers");
  uint64_t ilen, istride, vlen, vstride;
  const unsigned char *ib = view_bytes(m, index, sp.indices.bufferView, &ilen, &istride);
  const unsigned char *vb = view_bytes(m, index, sp.values.bufferView, &vlen, &vstride);
  check_span(index, "sparse indices", uint64_t(sp.indices.byteOffset), uint64_t(sp.count), uint64_t(s.isize),
             uint64_t(s.isize), ilen);
  check_span(index, "sparse values", uint64_t(sp.values.byteOffset), uint64_t(sp.count), l.elem, l.elem,
             vlen);
  s.sparse_indices = ib + uint64_t(sp.indices.byteOffset);
  s.sparse_values = vb + uint64_t(sp.values.byteOffset);
  return s;
}

// Calls fn(element, component, pointer) for every stored component of checked spans.
template <typename Fn>
void walk(const tinygltf::Accessor &a, int index, const Layout &l, const Spans &s, Fn &&fn) {
  if (s.base) {
    for (uint64_t i = 0; i < a.count; ++i) {
      const unsigned char *p = s.base + i * s.stride;
      for (int c = 0; c < l.ncomp; ++c) fn(i, c, p + uint64_t(c) * uint64_t(l.csize));
    }
  }
  if (!s.sparse_indices) return;
  const auto &sp = a.sparse;
  for (uint64_t k = 0; k < uint64_t(sp.count); ++k) {
    uint64_t target =
        uint64_t(read_component(s.sparse_indices + k * uint64_t(s.isize), sp.indices.componentType, false));
    if (target >= a.count)
      fail(index, "sparse index " + std::to_string(target) + " >= count " + std::to_string(a.count));
    const unsigned char *p = s.sparse_values + k * l.elem;
    for (int c = 0; c < l.ncomp; ++c) fn(target, c, p + uint64_t(c) * uint64_t(l.csize));
  }
}

}  // namespace

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    case TINYGLTF_TYPE_MAT2:
      return 4;
    case TINYGLTF_TYPE_MAT3:
      return 9;
    case TINYGLTF_TYPE_MAT4:
      return 16;
    default:
      return -1;
  }
}

int component_size(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return -1;
  }
}

namespace {

// Tightly packed data already in the output type: one range copy, no zero fill.
template <typename T>
bool packed_copy(const tinygltf::Model &m, int index, const tinygltf::Accessor &a, const Layout &l,
                 std::vector<T> *out) {
  if (a.sparse.isSparse || a.bufferView < 0 || a.count == 0) return false;
  uint64_t length, stride;
  const unsigned char *base = view_bytes(m, index, a.bufferView, &length, &stride);
  if (stride != 0 && stride != l.elem) return false;
  check_span(index, "data", a.byteOffset, a.count, l.elem, l.elem, length);
  const unsigned char *p = base + a.byteOffset;
  size_t n = size_t(a.count) * size_t(l.ncomp);
  if (reinterpret_cast<uintptr_t>(p) % alignof(T) == 0) {
    const T *typed = reinterpret_cast<const T *>(p);
    out->assign(typed, typed + n);
  } else {
    out->resize(n);
    std::memcpy(out->data(), p, n * sizeof(T));
  }
  return true;
}

}  // namespace

const void *packed_view(const tinygltf::Model &m, int index, int want, int *ncomp, size_t *count) {
  const tinygltf::Accessor &a = get(m, index);
  if (a.componentType != want || a.sparse.isSparse || a.bufferView < 0 || a.count == 0) return nullptr;
  if (want == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT && a.type != TINYGLTF_TYPE_SCALAR) return nullptr;
  Layout l = layout_of(a, index);
  if (a.count > kMaxElements) fail(index, "count is too large");
  uint64_t length, stride;
  const unsigned char *base = view_bytes(m, index, a.bufferView, &length, &stride);
  if (stride != 0 && stride != l.elem) return nullptr;
  check_span(index, "data", a.byteOffset, a.count, l.elem, l.elem, length);
  const unsigned char *p = base + a.byteOffset;
  if (reinterpret_cast<uintptr_t>(p) % 4 != 0) return nullptr;
  *ncomp = l.ncomp;
  *count = a.count;
  return p;
}

std::vector<float> decode_float(const tinygltf::Model &m, int index, int *ncomp, size_t *count) {
  const tinygltf::Accessor &a = get(m, index);
  Layout l = layout_of(a, index);
  if (a.count > kMaxElements) fail(index, "count is too large");
  const int ct = a.componentType;
  const bool norm = a.normalized;
  *ncomp = l.ncomp;
  *count = a.count;
  std::vector<float> out;
  if (ct == TINYGLTF_COMPONENT_TYPE_FLOAT && packed_copy(m, index, a, l, &out)) return out;
  const Spans spans = check_spans(m, index, a, l);
  out.assign(size_t(a.count) * size_t(l.ncomp), 0.0f);
  if (ct == TINYGLTF_COMPONENT_TYPE_FLOAT) {
    walk(a, index, l, spans, [&](uint64_t i, int c, const unsigned char *p) {
      std::memcpy(&out[size_t(i) * size_t(l.ncomp) + size_t(c)], p, 4);
    });
  } else {
    walk(a, index, l, spans, [&](uint64_t i, int c, const unsigned char *p) {
      out[size_t(i) * size_t(l.ncomp) + size_t(c)] = float(read_component(p, ct, norm));
    });
  }
  return out;
}

std::vector<uint32_t> decode_indices(const tinygltf::Model &m, int index, size_t *count) {
  const tinygltf::Accessor &a = get(m, index);
  Layout l = layout_of(a, index);
  if (a.type != TINYGLTF_TYPE_SCALAR) fail(index, "indices must be SCALAR");
  const int ct = a.componentType;
  if (ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    fail(index, "indices must be unsigned byte, short or int");
  if (a.count > kMaxElements) fail(index, "count is too large");
  *count = a.count;
  std::vector<uint32_t> out;
  if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT && packed_copy(m, index, a, l, &out)) return out;
  const Spans spans = check_spans(m, index, a, l);
  out.assign(size_t(a.count), 0u);
  walk(a, index, l, spans, [&](uint64_t i, int, const unsigned char *p) {
    uint32_t v;
    if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
      std::memcpy(&v, p, 4);
    } else if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
      uint16_t s;
      std::memcpy(&s, p, 2);
      v = s;
    } else {
      v = *p;
    }
    out[size_t(i)] = v;
  });
  return out;
}

}  // namespace suture
