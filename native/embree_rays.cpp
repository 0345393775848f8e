#include "embree_rays.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "errors.hpp"
#include "parallel.hpp"

namespace suture {

namespace {

constexpr size_t PACKET = 16;
constexpr size_t GRAIN = 4096;  // rays per thread at least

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
  parallel_for((n + PACKET - 1) / PACKET, threads, GRAIN / PACKET, [&](size_t lo, size_t hi) {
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

void EmbreeRays::first_prims(const Pinhole &cam, const int64_t *x, const int64_t *y, size_t n, int threads,
                             int64_t *prim) const {
  auto ray = [&](size_t i, float *org, float *dir) {
    double sx = ((double(x[i]) + 0.5) / cam.width * 2 - 1) * cam.tan * cam.aspect;
    double sy = (1 - (double(y[i]) + 0.5) / cam.height * 2) * cam.tan;
    double w[3];
    for (int c = 0; c < 3; ++c) w[c] = cam.forward[c] + sx * cam.right[c] + sy * cam.up[c];
    double len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (int c = 0; c < 3; ++c) org[c] = float(cam.eye[c]), dir[c] = float(w[c] / len);
  };
  trace16(scene_, n, threads, ray, [&](size_t base, size_t count, const RTCRayHit16 &rh) {
    for (size_t k = 0; k < count; ++k)
      prim[base + k] = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID ? int64_t(rh.hit.primID[k]) : -1;
  });
}

void EmbreeRays::occluded(const float *o, const float *d, const float *tfar, size_t n, bool negative_blocked,
                          int threads, uint8_t *blocked) const {
  constexpr size_t M = 256;
  parallel_for((n + M - 1) / M, threads, GRAIN / M, [&](size_t lo, size_t hi) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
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

}  // namespace suture
