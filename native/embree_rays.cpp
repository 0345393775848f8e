#include "embree_rays.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "errors.hpp"
#include "parallel.hpp"
#include "raygen.hpp"

namespace suture {

namespace {

constexpr size_t PACKET = 16;
// rays per chunk a thread takes (parallel_chunks: rays that stop at their first blocker, misses and rays
// that run to their end cost unlike amounts, so fixed halves of a batch leave a thread waiting)
constexpr size_t GRAIN = 4096;

std::string device_error(RTCDevice device) {
  RTCError e = rtcGetDeviceError(device);
  return "embree: error " + std::to_string(int(e));
}

}  // namespace

EmbreeRays::EmbreeRays(const float *corners, size_t triangles, int quality) : triangles_(triangles) {
  device_ = rtcNewDevice("verbose=0");
  if (!device_) throw FormatError("embree: cannot create a device");
  scene_ = rtcNewScene(device_);
  rtcSetSceneBuildQuality(scene_, RTCBuildQuality(quality));
  if (triangles > 0) {
    RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto *vert = static_cast<float *>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * triangles));
    auto *index = static_cast<unsigned *>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangles));
    if (!vert || !index) {
      rtcReleaseGeometry(geom);
      throw FormatError(device_error(device_));
    }
    std::copy(corners, corners + 9 * triangles, vert);
    for (size_t i = 0; i < 3 * triangles; ++i) index[i] = unsigned(i);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene_, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(scene_);
  if (rtcGetDeviceError(device_) != RTC_ERROR_NONE) throw FormatError(device_error(device_));
}

EmbreeRays::~EmbreeRays() {
  if (scene_) rtcReleaseScene(scene_);
  if (device_) rtcReleaseDevice(device_);
}

namespace {

// Traces n rays in packets of 16 on `threads` threads: ray(i, org, dir) gives ray i, read(base,
// count, rh) takes the hits of rays base .. base + count - 1 (a short last packet repeats its last
// ray in masked-off lanes).
template <class Ray, class Read>
void trace16(RTCScene scene, size_t n, int threads, Ray ray, Read read) {
  parallel_chunks((n + PACKET - 1) / PACKET, threads, GRAIN / PACKET, [&](size_t lo, size_t hi) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[PACKET];
    for (size_t p = lo; p < hi; ++p) {
      size_t base = p * PACKET, count = std::min(PACKET, n - base);
      for (size_t k = 0; k < PACKET; ++k) {
        float org[3], dir[3];
        ray(base + std::min(k, count - 1), org, dir);
        valid[k] = k < count ? -1 : 0;
        rh.ray.org_x[k] = org[0], rh.ray.org_y[k] = org[1], rh.ray.org_z[k] = org[2];
        rh.ray.dir_x[k] = dir[0], rh.ray.dir_y[k] = dir[1], rh.ray.dir_z[k] = dir[2];
        rh.ray.tnear[k] = 0.0f;
        rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
        rh.ray.time[k] = 0.0f;
        rh.ray.mask[k] = ~0u;
        rh.ray.id[k] = unsigned(k);
        rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, scene, &ctx, &rh);
      read(base, count, rh);
    }
  });
}

}  // namespace

void EmbreeRays::intersect(const float *o, const float *d, size_t n, int threads, int64_t *prim, float *tfar,
                           float *u, float *v, float *ng) const {
  auto ray = [&](size_t i, float *org, float *dir) {
    for (int c = 0; c < 3; ++c) org[c] = o[3 * i + c], dir[c] = d[3 * i + c];
  };
  trace16(scene_, n, threads, ray, [&](size_t base, size_t count, const RTCRayHit16 &rh) {
    for (size_t k = 0; k < count; ++k) {
      size_t i = base + k;
      bool hit = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
      prim[i] = hit ? int64_t(rh.hit.primID[k]) : -1;
      tfar[i] = hit ? rh.ray.tfar[k] : std::numeric_limits<float>::infinity();
      u[i] = hit ? rh.hit.u[k] : 0.0f;
      v[i] = hit ? rh.hit.v[k] : 0.0f;
      ng[3 * i] = hit ? rh.hit.Ng_x[k] : 0.0f;
      ng[3 * i + 1] = hit ? rh.hit.Ng_y[k] : 0.0f;
      ng[3 * i + 2] = hit ? rh.hit.Ng_z[k] : 0.0f;
    }
  });
}

namespace {

// The pinhole camera ray through pixel centre (x, y), as Camera.rays makes it: the direction forward + sx
// right
// + sy up in doubles, normalized, then float32, from the eye.
void camera_ray(const EmbreeRays::Pinhole &cam, int64_t x, int64_t y, float *org, float *dir) {
  double sx = ((double(x) + 0.5) / cam.width * 2 - 1) * cam.tan * cam.aspect;
  double sy = (1 - (double(y) + 0.5) / cam.height * 2) * cam.tan;
  double w[3];
  for (int c = 0; c < 3; ++c) w[c] = cam.forward[c] + sx * cam.right[c] + sy * cam.up[c];
  double len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  for (int c = 0; c < 3; ++c) org[c] = float(cam.eye[c]), dir[c] = float(w[c] / len);
}

}  // namespace

void EmbreeRays::first_prims(const Pinhole &cam, const int64_t *x, const int64_t *y, size_t n, int threads,
                             int64_t *prim) const {
  auto ray = [&](size_t i, float *org, float *dir) { camera_ray(cam, x[i], y[i], org, dir); };
  trace16(scene_, n, threads, ray, [&](size_t base, size_t count, const RTCRayHit16 &rh) {
    for (size_t k = 0; k < count; ++k)
      prim[base + k] = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID ? int64_t(rh.hit.primID[k]) : -1;
  });
}

void EmbreeRays::camera_hits(const Pinhole &cam, const int64_t *x, const int64_t *y, size_t n, int threads,
                             int64_t *prim, float *u, float *v, float *ng, float *dirs) const {
  auto ray = [&](size_t i, float *org, float *dir) { camera_ray(cam, x[i], y[i], org, dir); };
  trace16(scene_, n, threads, ray, [&](size_t base, size_t count, const RTCRayHit16 &rh) {
    for (size_t k = 0; k < count; ++k) {
      size_t i = base + k;
      bool hit = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
      prim[i] = hit ? int64_t(rh.hit.primID[k]) : -1;
      u[i] = hit ? rh.hit.u[k] : 0.0f;
      v[i] = hit ? rh.hit.v[k] : 0.0f;
      ng[3 * i] = hit ? rh.hit.Ng_x[k] : 0.0f;
      ng[3 * i + 1] = hit ? rh.hit.Ng_y[k] : 0.0f;
      ng[3 * i + 2] = hit ? rh.hit.Ng_z[k] : 0.0f;
      dirs[3 * i] = rh.ray.dir_x[k], dirs[3 * i + 1] = rh.ray.dir_y[k], dirs[3 * i + 2] = rh.ray.dir_z[k];
    }
  });
}

namespace {

constexpr size_t STREAM = 256;

// Occlusion rays gathered into streams of STREAM rays (rtcOccluded1M), each ray counted for its owner
// (counts[owner] += blocked) when its stream is traced.
class Stream {
 public:
  Stream(RTCScene scene, RTCIntersectContextFlags flags, int32_t *counts) : scene_(scene), counts_(counts) {
    rtcInitIntersectContext(&ctx_);
    ctx_.flags = flags;
  }
  void add(const float *org, const float *dir, float tfar, size_t owner) {
    RTCRay &r = rays_[m_];
    r.org_x = org[0], r.org_y = org[1], r.org_z = org[2];
    r.dir_x = dir[0], r.dir_y = dir[1], r.dir_z = dir[2];
    r.tnear = 0.0f;
    r.tfar = tfar;
    r.time = 0.0f;
    r.mask = ~0u;
    r.id = unsigned(m_);
    r.flags = 0;
    owner_[m_++] = owner;
    if (m_ == STREAM) flush();
  }
  void flush() {
    if (!m_) return;
    rtcOccluded1M(scene_, &ctx_, rays_, unsigned(m_), sizeof(RTCRay));
    for (size_t k = 0; k < m_; ++k)
      counts_[owner_[k]] += int32_t(rays_[k].tfar == -std::numeric_limits<float>::infinity());
    m_ = 0;
  }

 private:
  RTCScene scene_;
  int32_t *counts_;
  RTCIntersectContext ctx_;
  alignas(64) RTCRay rays_[STREAM];
  size_t owner_[STREAM];
  size_t m_ = 0;
};

}  // namespace

void EmbreeRays::occluded(const float *o, const float *d, const float *tfar, size_t n, bool negative_blocked,
                          int threads, uint8_t *blocked, bool coherent) const {
  constexpr size_t M = STREAM;
  parallel_chunks((n + M - 1) / M, threads, GRAIN / M, [&](size_t lo, size_t hi) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    alignas(64) RTCRay rays[M];
    size_t idx[M];
    for (size_t p = lo; p < hi; ++p) {
      size_t base = p * M, count = std::min(M, n - base), m = 0;
      for (size_t k = 0; k < count; ++k) {
        size_t i = base + k;
        float far = tfar[i];
        if (!(far >= 0.0f)) {
          blocked[i] = uint8_t(negative_blocked);
          continue;
        }
        RTCRay &r = rays[m];
        r.org_x = o[3 * i], r.org_y = o[3 * i + 1], r.org_z = o[3 * i + 2];
        r.dir_x = d[3 * i], r.dir_y = d[3 * i + 1], r.dir_z = d[3 * i + 2];
        r.tnear = 0.0f;
        r.tfar = far;
        r.time = 0.0f;
        r.mask = ~0u;
        r.id = unsigned(k);
        r.flags = 0;
        idx[m++] = i;
      }
      rtcOccluded1M(scene_, &ctx, rays, unsigned(m), sizeof(RTCRay));
      for (size_t k = 0; k < m; ++k)
        blocked[idx[k]] = uint8_t(rays[k].tfar == -std::numeric_limits<float>::infinity());
    }
  });
}

void EmbreeRays::ao_blocked(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
                            float far, int threads, int32_t *counts) const {
  const std::vector<uint32_t> first = raygen::first_hashes(k, raygen::AO_DIM);
  std::fill(counts, counts + n, 0);
  if (k <= 0) return;
  size_t grain = std::max<size_t>(1, GRAIN / size_t(k));
  parallel_chunks(n, threads, grain, [&](size_t lo, size_t hi) {
    // AO rays leave a point in every direction of its hemisphere: incoherent streams (2x the rate of
    // coherent ones on CesiumMan's, whose rays sorted by octant gain nothing either)
    auto stream = std::make_unique<Stream>(scene_, RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT, counts);
    for (size_t i = lo; i < hi; ++i) {
      const raygen::Frame frame(normals + 3 * i);
      float org[3] = {float(points[3 * i]), float(points[3 * i + 1]), float(points[3 * i + 2])}, dir[3];
      for (int s = 0; s < k; ++s) {
        raygen::ao_direction(frame, keys[i], s, first.data(), dir);
        stream->add(org, dir, far, i);
      }
    }
    stream->flush();
  });
}

size_t EmbreeRays::light_blocked(const double *points, const float *normals, const uint32_t *keys, size_t n,
                                 int k, const double *center, double radius, int threads,
                                 int32_t *counts) const {
  const std::vector<uint32_t> first = raygen::first_hashes(k, raygen::LIGHT_DIM);
  std::fill(counts, counts + n, 0);
  if (k <= 0) return 0;
  size_t grain = std::max<size_t>(1, GRAIN / size_t(k));
  std::atomic<size_t> traced{0};
  parallel_chunks(n, threads, grain, [&](size_t lo, size_t hi) {
    // a point's rays run to one small light: coherent streams (1.5x the rate of incoherent ones on
    // CesiumMan's shadow rays, with the same answers)
    auto stream = std::make_unique<Stream>(scene_, RTC_INTERSECT_CONTEXT_FLAG_COHERENT, counts);
    size_t cast = 0;
    for (size_t i = lo; i < hi; ++i) {
      const double *p = points + 3 * i;
      float org[3] = {float(p[0]), float(p[1]), float(p[2])}, dir[3], tfar;
      for (int s = 0; s < k; ++s) {
        if (!raygen::light_direction(p, normals + 3 * i, keys[i], s, first.data(), center, radius, dir,
                                     tfar)) {
          ++counts[i];  // behind the surface: shadowed without a ray
          continue;
        }
        stream->add(org, dir, tfar, i);
        ++cast;
      }
    }
    stream->flush();
    traced += cast;
  });
  return traced;
}

}  // namespace suture
