#include "dilate.hpp"

#include <algorithm>
#include <vector>

namespace suture {

namespace {

// The texels of one ring, row-major, with their double values and where each row's run starts.
struct Ring {
  std::vector<int64_t> texel;
  std::vector<double> value;    // c per texel
  std::vector<int64_t> row_at;  // h + 1 offsets into texel
};

}  // namespace

void dilate_rings(float *img, int h, int w, int c, const uint8_t *filled, int rings,
                  std::vector<int64_t> *changed, std::vector<float> *old) {
  const int64_t n = int64_t(h) * w;
  // 0: empty, 1: filled at the start, 2 + r: filled by ring r
  std::vector<uint8_t> state(size_t(n), 0);
  for (int64_t k = 0; k < n; ++k) state[size_t(k)] = filled[k] ? 1 : 0;
  std::vector<Ring> done;
  std::vector<double> acc(static_cast<size_t>(c), 0.0);
  for (int r = 0; r < rings && r < 250; ++r) {
    Ring ring;
    ring.row_at.assign(size_t(h) + 1, 0);
    for (int j = 0; j < h; ++j) {
      ring.row_at[size_t(j)] = int64_t(ring.texel.size());
      const int ja = (j + h - 1) % h, jb = (j + 1) % h;
      for (int i = 0; i < w; ++i) {
        if (state[size_t(int64_t(j) * w + i)]) continue;
        const int ia = (i + w - 1) % w, ib = (i + 1) % w;
        const int rows[3] = {ja, j, jb}, cols[3] = {ia, i, ib};
        bool any = false;
        for (int y = 0; y < 3 && !any; ++y)
          for (int x = 0; x < 3 && !any; ++x) any = state[size_t(int64_t(rows[y]) * w + cols[x])] != 0;
        if (!any) continue;
        const int64_t k = int64_t(j) * w + i;
        std::fill(acc.begin(), acc.end(), 0.0);
        double count = 0.0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (dx == 0 && dy == 0) continue;
            const int nj = (j - dy + h) % h, ni = (i - dx + w) % w;
            const int64_t q = int64_t(nj) * w + ni;
            const uint8_t s = state[size_t(q)];
            const double f = s ? 1.0 : 0.0;
            count += f;
            const float *px = img + q * c;
            const double *from = nullptr;
            if (s >= 2) {  // a texel of ring s - 2: its double value
              const Ring &d = done[size_t(s - 2)];
              auto lo = d.texel.begin() + d.row_at[size_t(nj)],
                   hi = d.texel.begin() + d.row_at[size_t(nj) + 1];
              from = d.value.data() + (std::lower_bound(lo, hi, q) - d.texel.begin()) * c;
            }
            for (int ch = 0; ch < c; ++ch) acc[size_t(ch)] += (from ? from[ch] : double(px[ch])) * f;
          }
        ring.texel.push_back(k);
        for (int ch = 0; ch < c; ++ch) ring.value.push_back(acc[size_t(ch)] / count);
      }
    }
    ring.row_at[size_t(h)] = int64_t(ring.texel.size());
    if (ring.texel.empty()) break;
    if (changed) changed->insert(changed->end(), ring.texel.begin(), ring.texel.end());
    if (old)
      for (int64_t k : ring.texel) old->insert(old->end(), img + k * c, img + (k + 1) * c);
    for (size_t t = 0; t < ring.texel.size(); ++t) {
      state[size_t(ring.texel[t])] = uint8_t(2 + r);
      for (int ch = 0; ch < c; ++ch)
        img[ring.texel[t] * c + ch] = float(ring.value[t * size_t(c) + size_t(ch)]);
    }
    done.push_back(std::move(ring));
  }
}

}  // namespace suture
