// Which pixels of a pinhole view any triangle can be seen through: a conservative coverage mask.
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// The pinhole camera of the renderer: the ray through pixel centre (x, y) has the direction
// forward + sx right + sy up, sx = ((x + 0.5) / width * 2 - 1) tan aspect, sy = (1 - (y + 0.5) / height * 2)
// tan (right, up and forward orthonormal).
struct PinholeView {
  double eye[3], forward[3], right[3], up[3];
  double tan, aspect;
  size_t width, height;
};

// cover (height * width, zeroed by the caller) is set to 1 at every pixel whose centre lies within a pixel
// of the projected bounding rectangle of one of the n triangles (corners: n * 9 doubles), so a pixel left at
// 0 has a primary ray that hits nothing. A triangle wholly behind the eye covers nothing; one reaching within
// a hair of the eye's plane (its projection unbounded) covers every pixel.
void screen_cover(const PinholeView &view, const double *corners, size_t n, uint8_t *cover);

}  // namespace suture
