#include "raster.hpp"

#include <algorithm>
#include <cmath>

namespace suture {

void rasterize(const double *xy, size_t n, int w, int h, int32_t *tri, float *bary) {
  for (size_t t = 0; t < n; ++t) {
    const double *p = xy + t * 6;
    double x0 = p[0], y0 = p[1], x1 = p[2], y1 = p[3], x2 = p[4], y2 = p[5];
    if (!std::isfinite(x0 + y0 + x1 + y1 + x2 + y2)) continue;
    double area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    if (area == 0.0) continue;
    double lo_x = std::min({x0, x1, x2}), hi_x = std::max({x0, x1, x2});
    double lo_y = std::min({y0, y1, y2}), hi_y = std::max({y0, y1, y2});
    int i0 = std::max(0, int(std::ceil(lo_x - 0.5))), i1 = std::min(w - 1, int(std::floor(hi_x - 0.5)));
    int j0 = std::max(0, int(std::ceil(lo_y - 0.5))), j1 = std::min(h - 1, int(std::floor(hi_y - 0.5)));
    if (lo_x - 0.5 > w || hi_x < -0.5 || lo_y - 0.5 > h || hi_y < -0.5) continue;
    for (int j = j0; j <= j1; ++j) {
      double cy = j + 0.5;
      for (int i = i0; i <= i1; ++i) {
        double cx = i + 0.5;
        double b0 = ((x1 - cx) * (y2 - cy) - (x2 - cx) * (y1 - cy)) / area;
        double b1 = ((x2 - cx) * (y0 - cy) - (x0 - cx) * (y2 - cy)) / area;
        double b2 = 1.0 - b0 - b1;
        if (b0 < 0 || b1 < 0 || b2 < 0) continue;
        size_t k = size_t(j) * size_t(w) + size_t(i);
        if (tri[k] >= 0) continue;
        tri[k] = int32_t(t);
        if (!bary) continue;
        bary[k * 3] = float(b0);
        bary[k * 3 + 1] = float(b1);
        bary[k * 3 + 2] = float(b2);
      }
    }
  }
}

}  // namespace suture
