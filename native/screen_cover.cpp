#include "screen_cover.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace suture {

void screen_cover(const PinholeView &view, const double *corners, size_t n, uint8_t *cover) {
  const double w = double(view.width), h = double(view.height);
  const double kx = w / (2.0 * view.tan * view.aspect), ky = h / (2.0 * view.tan);
  double scale = 0.0;  // the scene's extent from the eye, for the near-plane margin
  for (size_t i = 0; i < 9 * n; i += 3)
    for (int c = 0; c < 3; ++c) scale = std::max(scale, std::fabs(corners[i + c] - view.eye[c]));
  const double near = 1e-6 * std::max(scale, 1e-300);
  for (size_t t = 0; t < n; ++t) {
    const double *p = corners + 9 * t;
    double depth[3], px[3], py[3];
    for (int k = 0; k < 3; ++k) {
      double v[3] = {p[3 * k] - view.eye[0], p[3 * k + 1] - view.eye[1], p[3 * k + 2] - view.eye[2]};
      depth[k] = v[0] * view.forward[0] + v[1] * view.forward[1] + v[2] * view.forward[2];
      double r = v[0] * view.right[0] + v[1] * view.right[1] + v[2] * view.right[2];
      double u = v[0] * view.up[0] + v[1] * view.up[1] + v[2] * view.up[2];
      px[k] = (r / depth[k]) * kx + w / 2 - 0.5;  // the pixel whose centre the point projects to
      py[k] = h / 2 - (u / depth[k]) * ky - 0.5;
    }
    double lo_d = std::min({depth[0], depth[1], depth[2]}), hi_d = std::max({depth[0], depth[1], depth[2]});
    if (!(hi_d > 0.0)) continue;  // behind the eye: no ray with t >= 0 reaches it
    if (!(lo_d > near)) {         // across the eye's plane: its projection is unbounded
      std::memset(cover, 1, view.width * view.height);
      return;
    }
    double x0 = std::floor(std::min({px[0], px[1], px[2]})) - 1,
           x1 = std::ceil(std::max({px[0], px[1], px[2]})) + 1;
    double y0 = std::floor(std::min({py[0], py[1], py[2]})) - 1,
           y1 = std::ceil(std::max({py[0], py[1], py[2]})) + 1;
    if (!(x1 >= 0 && y1 >= 0 && x0 <= w - 1 && y0 <= h - 1)) continue;  // off the image
    size_t xa = size_t(std::max(x0, 0.0)), xb = size_t(std::min(x1, w - 1));
    size_t ya = size_t(std::max(y0, 0.0)), yb = size_t(std::min(y1, h - 1));
    for (size_t y = ya; y <= yb; ++y) std::memset(cover + y * view.width + xa, 1, xb - xa + 1);
  }
}

}  // namespace suture
