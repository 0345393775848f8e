// Ray queries on Embree 3 (Debian's libembree-dev): first hits in packets of 16 (rtcIntersect16),
// occlusion in streams of 256 rays (rtcOccluded1M: incoherent, 1.2x the rate of 16-ray packets and 1.5x
// single rays on the renderer's AO rays; coherent for rays to the light); the renderer's primary, light,
// shadow and AO rays, the secondary ones made inside the trace loops.
#pragma once
#include <embree3/rtcore.h>

#include <cstddef>
#include <cstdint>

namespace suture {

// One static triangle scene: (T, 3, 3) float32 corners, each triangle its own three vertices, so a
// hit's primitive id is the triangle's index. Rays start at t = 0 (callers offset secondary origins).
class EmbreeRays {
 public:
  // quality: the BVH build's RTC_BUILD_QUALITY (LOW 0, MEDIUM 1, HIGH 2).
  EmbreeRays(const float *corners, size_t triangles, int quality = 2);
  ~EmbreeRays();
  EmbreeRays(const EmbreeRays &) = delete;
  EmbreeRays &operator=(const EmbreeRays &) = delete;

  size_t triangles() const { return triangles_; }
  // First hits of n rays (origins, directions: n x 3): primitive id (-1: none), distance (inf: none),
  // barycentric u, v and the unnormalized geometric normal (n x 3).
  void intersect(const float *origins, const float *dirs, size_t n, int threads, int64_t *prim, float *tfar,
                 float *u, float *v, float *ng) const;
  // The primitive id (-1: none) the pinhole camera ray through each pixel centre (x[i], y[i]) hits first:
  // Camera.rays' arithmetic (the direction forward + sx right + sy up in doubles, normalized, then float32,
  // from the eye), the rays made inside the packet loop, only the ids written.
  struct Pinhole {
    double eye[3], forward[3], right[3], up[3];
    double tan, aspect, width, height;
  };
  void first_prims(const Pinhole &cam, const int64_t *x, const int64_t *y, size_t n, int threads,
                   int64_t *prim) const;
  // The same rays' first hits (as intersect's, but no distance) and their float32 directions (n x 3).
  void camera_hits(const Pinhole &cam, const int64_t *x, const int64_t *y, size_t n, int threads,
                   int64_t *prim, float *u, float *v, float *ng, float *dirs) const;
  // Whether the segment origin + t dir, 0 <= t <= tfar, hits a triangle. A negative tfar is not
  // traced: it is `negative_blocked` (a ray the caller counts as blocked) or free.
  // coherent: rays of nearby origins and directions (Embree traces them as packets).
  void occluded(const float *origins, const float *dirs, const float *tfar, size_t n, bool negative_blocked,
                int threads, uint8_t *blocked, bool coherent = false) const;
  // counts[i]: how many of point i's k AO rays (ao_rays' rays, made in the trace loop, never stored) are
  // blocked within far.
  void ao_blocked(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
                  float far, int threads, int32_t *counts) const;
  // counts[i]: how many of point i's k light rays (light_rays') are blocked or leave behind the surface
  // (not traced); returns the number traced.
  size_t light_blocked(const double *points, const float *normals, const uint32_t *keys, size_t n, int k,
                       const double *center, double radius, int threads, int32_t *counts) const;

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  size_t triangles_ = 0;
};

}  // namespace suture
