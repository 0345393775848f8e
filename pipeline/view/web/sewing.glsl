// Sewing the Seams' sampler (thesis Algorithm 1) in GLSL ES 3.00: the port of suture's CPU sampler
// (native/sewing.cpp, sew_sample) over the textures of schemas/continuity_map_gpu.md. Bilinear inside
// charts; in cells that list sewing triangles, the barycentric blend of the triangle holding the point
// (the nearest seam pair's shared triangles, off the seam then its chart's other shared triangles, then
// the non-shared ones); near a seam where no triangle holds the point, the triangles at the seam point
// nearest it, else the mean of both seam instances' bilinear values over their own charts' texels.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp isampler2D;

uniform sampler2D sewTexture;  // the base colour, RGBA8, row 0 = the image's top row, texelFetch only
uniform isampler2D sewCells;   // (W + 1) x (H + 1): start, count, quadrant bits
uniform isampler2D sewEntries;
uniform sampler2D sewPositions;  // 2 texels per triangle copy: (ax, ay, bx, by), (cx, cy, -, -)
uniform isampler2D sewTriangles;  // texel 0, texel 1, texel 2, seam pair
uniform sampler2D sewInstances;   // 3 texels per seam instance: segment, to-twin rows 0 and 1
uniform isampler2D sewInstanceChart;
uniform isampler2D sewChart;  // W x H chart id of each texel, -1 outside
uniform isampler2D sewNsTriangles;
uniform isampler2D sewNsStart;
uniform isampler2D sewNsRows;  // texel, float bits of the weight
uniform ivec2 sewSize;  // the map's grid: the texture's size, grown by sewPad
uniform ivec4 sewPad;   // texels the grid grows beyond the texture left, top, right, bottom (clamped charts)
uniform ivec2 sewWrap;  // 0 repeat, 1 clamp, 2 mirror
uniform int sewT;       // shared triangles
uniform int sewLine;    // texels per row of the linear textures
uniform float sewBand;

// The float32 counterpart of the CPU's double-precision tolerance (1e-7 pixels): 1e-4 pixels up to a
// 1024-texel side (a float32 uv there is good to 6e-5 pixels), in proportion above. Tighter, points
// on seam edges fall out of their triangles; looser, points just outside a non-shared triangle,
// where the CPU takes the fallback mean, fall in (CesiumMan: 133 / 6 / 10 of 74,347 probes off by
// more than 1e-3 at 3e-5 / 1e-4 / 4e-4 pixels).
float sewTolerance() { return 1e-4 * max(1.0, float(max(sewSize.x, sewSize.y)) / 1024.0); }

ivec2 sewAt(int i) { return ivec2(i % sewLine, i / sewLine); }

// A point of the texture (st) as a point of the map's grid (the same uv without padding).
vec2 sewToGrid(vec2 uv) {
  if (sewPad == ivec4(0)) return uv;
  vec2 own = vec2(sewSize - sewPad.xy - sewPad.zw);
  return vec2((uv.x * own.x + float(sewPad.x)) / float(sewSize.x),
              1.0 - ((1.0 - uv.y) * own.y + float(sewPad.y)) / float(sewSize.y));
}

int sewWrapIndex(int i, int n, int mode) {
  if (mode == 1) return clamp(i, 0, n - 1);
  if (mode == 2) {
    int period = 2 * n, k = ((i % period) + period) % period;
    return k >= n ? period - 1 - k : k;
  }
  return ((i % n) + n) % n;
}

vec4 sewTexel(int index) { return texelFetch(sewTexture, ivec2(index % sewSize.x, index / sewSize.x), 0); }

vec4 sewBilinear(vec2 uv) {
  float x = uv.x * float(sewSize.x) - 0.5, y = (1.0 - uv.y) * float(sewSize.y) - 0.5;
  float x0 = floor(x), y0 = floor(y), fx = x - x0, fy = y - y0;
  int xa = sewWrapIndex(int(x0), sewSize.x, sewWrap.x), xb = sewWrapIndex(int(x0) + 1, sewSize.x, sewWrap.x);
  int ya = sewWrapIndex(int(y0), sewSize.y, sewWrap.y), yb = sewWrapIndex(int(y0) + 1, sewSize.y, sewWrap.y);
  vec4 top = texelFetch(sewTexture, ivec2(xa, ya), 0) * (1.0 - fx) + texelFetch(sewTexture, ivec2(xb, ya), 0) * fx;
  vec4 bottom = texelFetch(sewTexture, ivec2(xa, yb), 0) * (1.0 - fx) + texelFetch(sewTexture, ivec2(xb, yb), 0) * fx;
  return top * (1.0 - fy) + bottom * fy;
}

// Bilinear over the corners whose texel is in chart `id` only (weights renormalized); false when none is.
bool sewChartBilinear(int id, vec2 uv, out vec4 o) {
  float x = uv.x * float(sewSize.x) - 0.5, y = (1.0 - uv.y) * float(sewSize.y) - 0.5;
  float x0 = floor(x), y0 = floor(y), fx = x - x0, fy = y - y0;
  o = vec4(0.0);
  float total = 0.0;
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) {
      ivec2 t = ivec2(sewWrapIndex(int(x0) + a, sewSize.x, sewWrap.x), sewWrapIndex(int(y0) + b, sewSize.y, sewWrap.y));
      if (texelFetch(sewChart, t, 0).r != id) continue;
      float wgt = (a == 1 ? fx : 1.0 - fx) * (b == 1 ? fy : 1.0 - fy);
      total += wgt;
      o += wgt * texelFetch(sewTexture, t, 0);
    }
  if (total <= 1e-12) return false;
  o /= total;
  return true;
}

float sewSegDist(vec4 s, vec2 p) {
  vec2 d = s.zw - s.xy;
  float l2 = dot(d, d);
  float t = l2 > 0.0 ? clamp(dot(p - s.xy, d) / l2, 0.0, 1.0) : 0.0;
  return length(p - (s.xy + t * d));
}

int sewPair(int t) { return texelFetch(sewTriangles, sewAt(t), 0).w; }
int sewInstChart(int inst) { return texelFetch(sewInstanceChart, sewAt(inst), 0).r; }

// The seam instance nearest p (pixels) among those the cell's entries list (ties: the lower pair, then
// side 0); pair -1 when the cell lists none.
void sewNearest(int start, int count, vec2 p, out float near, out int nearPair, out int nearSide) {
  near = 3.0e38;
  nearPair = -1;
  nearSide = 0;
  for (int k = 0; k < count; ++k) {
    int e = texelFetch(sewEntries, sewAt(start + k), 0).r;
    if (e >= 0 && (e >> 1) >= sewT) continue;
    int inst = e >= 0 ? 2 * sewPair(e >> 1) + (e & 1) : -e - 1;
    int side = inst & 1, pr = inst >> 1;
    float d = sewSegDist(texelFetch(sewInstances, sewAt(3 * inst), 0), p);
    if (d < near || (d == near && (pr < nearPair || (pr == nearPair && side < nearSide)))) {
      near = d;
      nearPair = pr;
      nearSide = side;
    }
  }
}

// For the cross-seam error: the seam point q nearest uv (on the nearest listed seam instance, within
// `reach` pixels) and its twin on the other instance, both as uvs; false away from every seam.
bool sewSeamPoint(vec2 uv, float reach, out vec2 quv, out vec2 tuv) {
  vec2 own = vec2(sewSize - sewPad.xy - sewPad.zw);
  float x = uv.x * own.x + float(sewPad.x) - 0.5, y = (1.0 - uv.y) * own.y + float(sewPad.y) - 0.5;
  float fi = floor(x), fj = floor(y);
  quv = tuv = uv;
  if (fi < -1.0 || fi > float(sewSize.x - 1) || fj < -1.0 || fj > float(sewSize.y - 1)) return false;
  ivec4 cell = texelFetch(sewCells, ivec2(int(fi) + 1, int(fj) + 1), 0);
  if (cell.y <= 0) return false;
  vec2 p = vec2(x + 0.5, y + 0.5);
  float near;
  int pr, side;
  sewNearest(cell.x, cell.y, p, near, pr, side);
  if (pr < 0 || near > reach) return false;
  int inst = 2 * pr + side;
  vec4 s = texelFetch(sewInstances, sewAt(3 * inst), 0);
  vec2 d = s.zw - s.xy;
  float l2 = dot(d, d);
  vec2 q = s.xy + (l2 > 0.0 ? clamp(dot(p - s.xy, d) / l2, 0.0, 1.0) : 0.0) * d;
  vec4 r0 = texelFetch(sewInstances, sewAt(3 * inst + 1), 0), r1 = texelFetch(sewInstances, sewAt(3 * inst + 2), 0);
  vec2 t = vec2(dot(r0.xyz, vec3(q, 1.0)), dot(r1.xyz, vec3(q, 1.0)));
  vec2 at = vec2(sewPad.xy);  // back to the texture's uvs
  quv = vec2((q.x - at.x) / own.x, 1.0 - (q.y - at.y) / own.y);
  tuv = vec2((t.x - at.x) / own.x, 1.0 - (t.y - at.y) / own.y);
  return true;
}

// The sewing triangle holding p (pixels) among the `count` entries from `start` of its cell, given the
// nearest listed seam instance (nearPair, nearSide) at distance `near` (Algorithm 1's search: the
// nearest pair's shared triangles, off the seam its chart's other shared triangles, then the non-shared
// ones); sets hit or nsHit, the barycentrics and way (1 or 2), else leaves them.
void sewFind(int start, int count, vec2 p, float near, int nearPair, int nearSide, inout int hit, inout int nsHit,
             inout vec3 hb, inout int way) {
  int nearChart = nearPair >= 0 ? sewInstChart(2 * nearPair + nearSide) : -1;
  for (int round = 0; round < 3 && hit < 0 && nsHit < 0; ++round) {
    if (round == 1 && near <= sewTolerance()) continue;  // on the seam
    for (int k = 0; k < count && hit < 0 && nsHit < 0; ++k) {
      int e = texelFetch(sewEntries, sewAt(start + k), 0).r;
      if (e < 0) continue;
      int t = e >> 1, side = e & 1, copy;
      if (t >= sewT) {
        if (round != 2) continue;
        copy = t + sewT;
      } else {
        int pt = sewPair(t);
        bool nearest = pt == nearPair && side == nearSide;
        if (round == 2 || (round == 0) != nearest || (round == 1 && sewInstChart(2 * pt + side) != nearChart)) continue;
        copy = e;
      }
      vec4 P0 = texelFetch(sewPositions, sewAt(2 * copy), 0);
      vec2 c = texelFetch(sewPositions, sewAt(2 * copy + 1), 0).xy;
      vec2 a = P0.xy, b = P0.zw;
      float det = (b.y - c.y) * (a.x - c.x) + (c.x - b.x) * (a.y - c.y);
      if (abs(det) < 1e-30) continue;
      float b0 = ((b.y - c.y) * (p.x - c.x) + (c.x - b.x) * (p.y - c.y)) / det;
      float b1 = ((c.y - a.y) * (p.x - c.x) + (a.x - c.x) * (p.y - c.y)) / det;
      float b2 = 1.0 - b0 - b1;
      float reach = -sewTolerance() / abs(det);  // a distance tolerance: slivers keep their points
      if (b0 >= reach * length(b - c) && b1 >= reach * length(a - c) && b2 >= reach * length(a - b)) {
        if (t >= sewT) {
          nsHit = t - sewT;
          way = 2;
        } else {
          hit = t;
          way = 1;
        }
        hb = vec3(b0, b1, b2);
      }
    }
  }
}

// The filtered value at uv (st, v up, a point of the texture); `way`: 0 bilinear, 1 shared triangles, 2 non-shared, 3 the mean
// of both instances, 4 bilinear in a listed cell, 5 the triangles at the nearest seam point (numbered as
// the CPU sampler's explain output).
vec4 sewSample(vec2 uv, out int way) {
  way = 0;
  // the point's pixel on the grid from the texture's uv in one step, as the CPU sampler computes it
  vec2 own = vec2(sewSize - sewPad.xy - sewPad.zw);
  float x = uv.x * own.x + float(sewPad.x) - 0.5, y = (1.0 - uv.y) * own.y + float(sewPad.y) - 0.5;
  if (sewPad != ivec4(0)) uv = vec2((x + 0.5) / float(sewSize.x), 1.0 - (y + 0.5) / float(sewSize.y));
  float fi = floor(x), fj = floor(y);
  if (fi < -1.0 || fi > float(sewSize.x - 1) || fj < -1.0 || fj > float(sewSize.y - 1)) return sewBilinear(uv);
  ivec4 cell = texelFetch(sewCells, ivec2(int(fi) + 1, int(fj) + 1), 0);
  int start = cell.x, count = cell.y;
  if (count <= 0) return sewBilinear(uv);
  way = 4;
  vec2 p = vec2(x + 0.5, y + 0.5);
  int bit = 2 * int(y - fj >= 0.5) + int(x - fi >= 0.5);
  bool search = ((cell.z >> bit) & 1) != 0;
  // the nearest seam instance among the listed ones decides (ties: the lower pair)
  float near;
  int nearPair, nearSide;
  sewNearest(start, count, p, near, nearPair, nearSide);
  int hit = -1, nsHit = -1;
  vec3 hb = vec3(0.0);
  if (search) sewFind(start, count, p, near, nearPair, nearSide, hit, nsHit, hb, way);
  if (hit < 0 && nsHit < 0 && nearPair >= 0 && near <= sewBand) {
    // no triangle holds the point (just off a chart's corner): the triangles at the nearest point of
    // the nearest seam instance, the limit of the chart's values there and the twin chart's value
    vec4 s = texelFetch(sewInstances, sewAt(3 * (2 * nearPair + nearSide)), 0);
    vec2 d = s.zw - s.xy;
    float l2 = dot(d, d);
    vec2 q = s.xy + (l2 > 0.0 ? clamp(dot(p - s.xy, d) / l2, 0.0, 1.0) : 0.0) * d;
    float qi = floor(q.x - 0.5), qj = floor(q.y - 0.5);
    if (qi >= -1.0 && qi <= float(sewSize.x - 1) && qj >= -1.0 && qj <= float(sewSize.y - 1)) {
      ivec4 qc = texelFetch(sewCells, ivec2(int(qi) + 1, int(qj) + 1), 0);
      int qbit = 2 * int(q.y - 0.5 - qj >= 0.5) + int(q.x - 0.5 - qi >= 0.5);
      if (qc.y > 0 && ((qc.z >> qbit) & 1) != 0) {
        sewFind(qc.x, qc.y, q, 0.0, nearPair, nearSide, hit, nsHit, hb, way);
        if (hit >= 0 || nsHit >= 0) way = 5;
      }
    }
  }
  if (nsHit >= 0) {
    ivec4 tv = texelFetch(sewNsTriangles, sewAt(nsHit), 0);
    vec4 val = vec4(0.0);
    for (int m = 0; m < 3; ++m) {
      int v = m == 0 ? tv.x : (m == 1 ? tv.y : tv.z);
      int r0 = texelFetch(sewNsStart, sewAt(v), 0).r, r1 = texelFetch(sewNsStart, sewAt(v + 1), 0).r;
      for (int r = r0; r < r1; ++r) {
        ivec2 row = texelFetch(sewNsRows, sewAt(r), 0).rg;
        val += hb[m] * intBitsToFloat(row.y) * sewTexel(row.x);
      }
    }
    return val;
  }
  if (hit >= 0) {
    ivec4 tv = texelFetch(sewTriangles, sewAt(hit), 0);
    return hb.x * sewTexel(tv.x) + hb.y * sewTexel(tv.y) + hb.z * sewTexel(tv.z);
  }
  if (nearPair >= 0 && near <= sewBand) {
    int inst = 2 * nearPair + nearSide;
    vec4 r0 = texelFetch(sewInstances, sewAt(3 * inst + 1), 0), r1 = texelFetch(sewInstances, sewAt(3 * inst + 2), 0);
    vec2 twin = vec2(dot(r0.xyz, vec3(p, 1.0)), dot(r1.xyz, vec3(p, 1.0)));
    vec2 tuv = vec2(twin.x / float(sewSize.x), 1.0 - twin.y / float(sewSize.y));
    int own = sewInstChart(inst), other = sewInstChart(2 * nearPair + 1 - nearSide);
    vec4 v0, v1;
    bool ok0 = sewChartBilinear(own, uv, v0), ok1 = sewChartBilinear(other, tuv, v1);
    if (!ok0 && !ok1) {  // neither chart has a texel in reach (tiny charts): plain lookups
      v0 = sewBilinear(uv);
      v1 = sewBilinear(tuv);
      ok0 = ok1 = true;
    }
    way = 3;
    return ok0 && ok1 ? 0.5 * (v0 + v1) : (ok1 ? v1 : v0);
  }
  return sewBilinear(uv);
}
