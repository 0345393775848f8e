#include "cover.hpp"

namespace suture {

namespace {

double cross(double ux, double uy, double vx, double vy) { return ux * vy - uy * vx; }

double sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

}  // namespace

void points_covered(const double *pts, size_t n, const double *corners, const int64_t *lo, const int64_t *hi,
                    double eps, uint8_t *covered) {
  for (size_t q = 0; q < n; ++q) {
    double px = pts[2 * q], py = pts[2 * q + 1];
    uint8_t in = 0;
    for (int64_t t = lo[q]; t < hi[q] && !in; ++t) {
      const double *c = corners + 6 * t;
      double ax = c[0], ay = c[1], bx = c[2], by = c[3], cx = c[4], cy = c[5];
      double s = sign(cross(bx - ax, by - ay, cx - ax, cy - ay));
      in = cross(bx - ax, by - ay, px - ax, py - ay) * s > eps &&
           cross(cx - bx, cy - by, px - bx, py - by) * s > eps &&
           cross(ax - cx, ay - cy, px - cx, py - cy) * s > eps;
    }
    covered[q] = in;
  }
}

}  // namespace suture
