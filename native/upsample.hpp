// One I-Render pass: an (N, M) I-Buffer level up to (2N-1, 2M-1).
#pragma once
#include <cstddef>
#include <cstdint>

namespace suture {

// prev_f: (n*m, width) float32, prev_key: (n*m, 4) int32 (triangle + 1 or 0 for none, cluster, look, lit).
// Fills cur_key, and cur_f for reused (kind 0) and interpolated (kind 1) hits; cur_f comes zeroed and is
// not written for misses (no attributes: a level's background costs no page of it) or for evaluated samples
// (kind 2, keys zeroed: left for the caller). Interpolation averages 2 or 4 neighbours whose
// cluster and lit agree (and, with geom.on, no crease, crack or fold lies between them: see GeomCheck), then
// renormalizes columns [normal, normal + 3); width 0 classifies (keys and kinds only). An interpolated UV
// must land in its cluster's chart: the texture of look l has texels look_w[l] x look_h[l] at
// chart_map[look_off[l]...] (row-major, chart id per texel centre, -1 none) and cluster c lies in chart
// cluster_chart[c] (-1: not checked). A sample none of whose four bilinear texels is in that chart is left to
// the caller to evaluate (kind 2). n_looks 0 turns the check off.
struct ChartCheck {
  const int32_t *cluster_chart = nullptr;
  size_t n_clusters = 0;
  const int32_t *chart_map = nullptr;
  const int64_t *look_off = nullptr;
  const int32_t *look_w = nullptr, *look_h = nullptr;
  size_t n_looks = 0;
  size_t uv = 0;  // the UV columns of the floats
};

// Geometry between interpolated samples (on: width holds positions at [pos, pos + 3), unit shading normals
// at [normal, normal + 3) and geometric normals of any length at [facet, facet + 3)): hit neighbours
// interpolate only when, pairwise, their shading normals are within acos(min_cos) and the chord between
// them lies within max_slope (the sine of its angle) of each one's facet plane.
struct GeomCheck {
  bool on = false;
  size_t pos = 0, normal = 0;
  float min_cos = 1.0f, max_slope = 0.0f;
  size_t facet = 0;  // columns [facet, facet + 3): the geometric normal (any length) the chord is held to
  // With uv_jacobian (n_tris rows of 8: a triangle's 2 x 3 derivative of UV along world positions, then
  // its texture's width and height, 0 unchecked) and the UVs at [uv, uv + 2): two hit samples whose keys
  // name their triangles (key[0] - 1) interpolate only when their UV difference is what either triangle's
  // map predicts for their chord, within max_texels texels.
  const float *uv_jacobian = nullptr;
  size_t n_tris = 0, uv = 0;
  float max_texels = 0.0f;
  // With max_contrast >= 0 (and the columns there): hit neighbours whose lighting differs by more than
  // max_contrast after display gamma are evaluated between: L = (0.3 AO + 0.9 (1 - shadow))^(1/2.2), AO at
  // column ao and the shadow ratio at ao + 1 (the shading's weights with the key light's cosine at 1). A
  // groove's wall, a contact shadow or a penumbra changes faster than the grid, and the same difference
  // shows more in the dark.
  size_t ao = 0;
  float max_contrast = -1.0f;
};

void upsample(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t width, size_t normal,
              bool force, float *cur_f, int32_t *cur_key, int8_t *kinds, const ChartCheck &check = {},
              const GeomCheck &geom = {});

// Secondary terms at a coarser rate: for new samples `samples` (rows of the (2n-1)-wide level) whose first
// hits are known (sample_f: count rows of sample_width floats in the columns of prev_f; sample_key their
// keys), which of their AO and shadow ratios may come from their previous-level neighbours, and those ratios
// (count x 2: the neighbours' means). A neighbour qualifies when it and the sample are hit, it lies in the
// sample's region (region[cluster], when region is given) and no crease or depth step lies between it and
// the sample's first hit (geom's normals and facet planes); for the shadow ratio it must also be lit as the
// sample is (5.3.1). ok[s] is 3 (both terms) with at least min_neighbours distinct lit-alike neighbours whose
// lighting (geom.ao, see GeomCheck) differs by at most geom.max_contrast; else 1 (the AO ratio alone) when
// min_neighbours qualifying ones differ by at most that in the lighting their AO gives beside the darkest
// shadow ratio among them (full shadow for an unlit sample); else 2 (the shadow ratio alone) when
// min_neighbours lit-alike ones do beside their darkest AO, or min_shadow (0: min_neighbours) lit-alike ones
// do with shadow ratios of exactly 0 or 1 (no penumbra) and no hit neighbour lit otherwise; else 0.
void lighting_between(const float *prev_f, const int32_t *prev_key, size_t n, size_t m, size_t width,
                      const int64_t *samples, size_t count, const float *sample_f, size_t sample_width,
                      const int32_t *sample_key, const int64_t *region, size_t n_regions,
                      size_t min_neighbours, const GeomCheck &geom, uint8_t *ok, float *ratios,
                      size_t min_shadow = 0);

}  // namespace suture
