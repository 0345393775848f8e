// Bindings of the render stage's kernels: Embree ray queries in packets, secondary-ray generation,
// I-Render's upsampling pass, the view's coverage mask and Lambert shading of the sample records.
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <vector>

#include "bindings.hpp"
#include "embree_rays.hpp"
#include "hit_attributes.hpp"
#include "probe.hpp"
#include "raygen.hpp"
#include "screen_cover.hpp"
#include "shade.hpp"
#include "upsample.hpp"

namespace suture {

using namespace nb::literals;

void bind_render(nb::module_ &m) {
  using Rays = In<float, nb::shape<-1, 3>>;
  nb::class_<EmbreeRays>(
      m, "EmbreeRays",
      "A static triangle scene on Embree 3: first hits 16 rays at a time (rtcIntersect16), "
      "occlusion in streams (rtcOccluded1M); rays start at t = 0.")
      .def(
          "__init__",
          [](EmbreeRays *self, In<float, nb::shape<-1, 3, 3>> corners, int quality) {
            size_t t = corners.shape(0);
            require(t < (size_t(1) << 31) / 3, "EmbreeRays: too many triangles");
            require(quality >= 0 && quality <= 2,
                    "EmbreeRays: quality must be 0 (low), 1 (medium) or 2 (high)");
            for (size_t i = 0; i < 9 * t; ++i)
              require(std::isfinite(corners.data()[i]), "EmbreeRays: corners must be finite");
            nb::gil_scoped_release release;
            new (self) EmbreeRays(corners.data(), t, quality);
          },
          "corners"_a, "quality"_a = 2,
          "From (T, 3, 3) float32 triangle corners; a hit's primitive id is its triangle; quality: the "
          "BVH build's, 0 low, 1 medium, 2 high.")
      .def_prop_ro("triangles", &EmbreeRays::triangles)
      .def(
          "intersect",
          [](const EmbreeRays &self, Rays origins, Rays dirs, int threads) {
            size_t n = origins.shape(0);
            require(dirs.shape(0) == n, "intersect: origins and directions disagree in length");
            std::vector<int64_t> prim(n);
            std::vector<float> tfar(n), u(n), v(n), ng(3 * n);
            {
              nb::gil_scoped_release release;
              self.intersect(origins.data(), dirs.data(), n, threads, prim.data(), tfar.data(), u.data(),
                             v.data(), ng.data());
            }
            nb::dict out;
            out["primID"] = to_numpy(std::move(prim), {n});
            out["tfar"] = to_numpy(std::move(tfar), {n});
            out["u"] = to_numpy(std::move(u), {n});
            out["v"] = to_numpy(std::move(v), {n});
            out["Ng"] = to_numpy(std::move(ng), {n, size_t(3)});
            return out;
          },
          "origins"_a, "dirs"_a, "threads"_a = 2,
          "First hits: {primID (-1: none), tfar (inf: none), u, v, Ng (unnormalized geometric normal)}.")
      .def(
          "first_prims",
          [](const EmbreeRays &self, std::array<double, 3> eye, std::array<double, 3> forward,
             std::array<double, 3> right, std::array<double, 3> up, double tan, double aspect, double width,
             double height, In<int64_t> x, In<int64_t> y, int threads) {
            size_t n = x.shape(0);
            require(y.shape(0) == n, "first_prims: x and y disagree in length");
            std::vector<int64_t> prim(n);
            EmbreeRays::Pinhole cam;
            for (int c = 0; c < 3; ++c)
              cam.eye[c] = eye[c], cam.forward[c] = forward[c], cam.right[c] = right[c], cam.up[c] = up[c];
            cam.tan = tan, cam.aspect = aspect, cam.width = width, cam.height = height;
            {
              nb::gil_scoped_release release;
              self.first_prims(cam, x.data(), y.data(), n, threads, prim.data());
            }
            return to_numpy(std::move(prim), {n});
          },
          "eye"_a, "forward"_a, "right"_a, "up"_a, "tan"_a, "aspect"_a, "width"_a, "height"_a, "x"_a, "y"_a,
          "threads"_a = 2,
          "The primitive id (-1: none) each pinhole camera ray through pixel centre (x, y) hits first.")
      .def(
          "occluded",
          [](const EmbreeRays &self, Rays origins, Rays dirs, In<float> tfar, bool negative_blocked,
             int threads, bool coherent) {
            size_t n = origins.shape(0);
            require(dirs.shape(0) == n && tfar.shape(0) == n, "occluded: ray arrays disagree in length");
            std::vector<uint8_t> blocked(n);
            {
              nb::gil_scoped_release release;
              self.occluded(origins.data(), dirs.data(), tfar.data(), n, negative_blocked, threads,
                            blocked.data(), coherent);
            }
            return to_numpy(std::move(blocked), {n});
          },
          "origins"_a, "dirs"_a, "tfar"_a, "negative_blocked"_a = false, "threads"_a = 2,
          "coherent"_a = false,
          "1 where the segment 0 <= t <= tfar hits a triangle; a negative tfar is not traced and counts "
          "as negative_blocked; coherent: rays of nearby origins and directions, traced as packets.")
      .def(
          "ao_blocked",
          [](const EmbreeRays &self, In<double, nb::shape<-1, 3>> points, In<float, nb::shape<-1, 3>> normals,
             In<uint32_t> keys, int k, float far, int threads) {
            size_t n = points.shape(0);
            require(normals.shape(0) == n && keys.shape(0) == n && k >= 0, "ao_blocked: sizes disagree");
            std::vector<int32_t> counts(n);
            {
              nb::gil_scoped_release release;
              self.ao_blocked(points.data(), normals.data(), keys.data(), n, k, far, threads, counts.data());
            }
            return to_numpy(std::move(counts), {n});
          },
          "points"_a, "normals"_a, "keys"_a, "k"_a, "far"_a, "threads"_a = 2,
          "int32 per point: how many of its k AO rays (ao_rays' rays, made inside the trace loop) are "
          "blocked "
          "within far.")
      .def(
          "light_blocked",
          [](const EmbreeRays &self, In<double, nb::shape<-1, 3>> points, In<float, nb::shape<-1, 3>> normals,
             In<uint32_t> keys, int k, std::array<double, 3> center, double radius, int threads) {
            size_t n = points.shape(0);
            require(normals.shape(0) == n && keys.shape(0) == n && k >= 0, "light_blocked: sizes disagree");
            std::vector<int32_t> counts(n);
            size_t traced;
            {
              nb::gil_scoped_release release;
              traced = self.light_blocked(points.data(), normals.data(), keys.data(), n, k, center.data(),
                                          radius, threads, counts.data());
            }
            return nb::make_tuple(to_numpy(std::move(counts), {n}), traced);
          },
          "points"_a, "normals"_a, "keys"_a, "k"_a, "center"_a, "radius"_a, "threads"_a = 2,
          "(int32 per point: how many of its k light rays (light_rays') are blocked or leave behind the "
          "surface, the number of rays traced: those in front).");

  m.def(
      "probe",
      [](const EmbreeRays &es, std::array<double, 3> eye, std::array<double, 3> forward,
         std::array<double, 3> right, std::array<double, 3> up, double tan, double aspect, double width,
         double height, In<int64_t> x, In<int64_t> y, In<double, nb::shape<-1, 3, 3>> tri,
         In<float, nb::shape<-1, 3, 3>> normals, In<double, nb::shape<-1, 3, 2>> uv,
         std::optional<In<float, nb::shape<-1, 3, 3>>> colors, In<int64_t> cluster, In<int64_t> look_of,
         double eps, std::array<double, 3> light, int threads) {
        size_t n = x.shape(0), t = tri.shape(0);
        require(y.shape(0) == n, "probe: x and y disagree in length");
        require(t == es.triangles() && normals.shape(0) == t && uv.shape(0) == t && cluster.shape(0) == t &&
                    look_of.shape(0) == t && (!colors || colors->shape(0) == t),
                "probe: the scene's arrays disagree with its triangles");
        EmbreeRays::Pinhole cam;
        for (int c = 0; c < 3; ++c)
          cam.eye[c] = eye[c], cam.forward[c] = forward[c], cam.right[c] = right[c], cam.up[c] = up[c];
        cam.tan = tan, cam.aspect = aspect, cam.width = width, cam.height = height;
        ProbeScene sc{tri.data(),     normals.data(), uv.data(), colors ? colors->data() : nullptr,
                      cluster.data(), look_of.data(), eps,       {light[0], light[1], light[2]}};
        std::unique_ptr<float[]> f(new float[n * 16]);  // probe writes every row
        std::unique_ptr<int32_t[]> key(new int32_t[n * 4]);
        size_t traced;
        {
          nb::gil_scoped_release release;
          traced = probe(es, cam, x.data(), y.data(), n, sc, threads, f.get(), key.get());
        }
        return nb::make_tuple(to_numpy(std::move(f), {n, size_t(16)}),
                              to_numpy(std::move(key), {n, size_t(4)}), traced);
      },
      "es"_a, "eye"_a, "forward"_a, "right"_a, "up"_a, "tan"_a, "aspect"_a, "width"_a, "height"_a, "x"_a,
      "y"_a, "tri"_a, "normals"_a, "uv"_a, "colors"_a.none(), "cluster"_a, "look_of"_a, "eps"_a, "light"_a,
      "threads"_a = 2,
      "The pinhole camera rays through pixel centres (x, y) (first_prims' rays) probed into packed records "
      "(Samples.pack's (n, 16) float32 and (n, 4) int32: the first hit's attributes, the lit mask of the "
      "light's centre), and the number of light rays traced.");

  using Pts = In<double, nb::shape<-1, 3>>;
  using Nrm = In<float, nb::shape<-1, 3>>;
  using Keys = In<uint32_t>;
  using Out3 = Out<float, nb::shape<-1, 3>>;
  // The rays go into the caller's buffers (reused chunk after chunk: fresh pages cost a fault and a
  // zeroing each); they must hold at least points * k rows.
  m.def(
      "ao_rays",
      [](Pts points, Nrm normals, Keys keys, int k, Out3 origins, Out3 dirs, int threads) {
        size_t n = points.shape(0);
        require(normals.shape(0) == n && keys.shape(0) == n && k >= 0, "ao_rays: sizes disagree");
        size_t total = n * size_t(k);
        require(origins.shape(0) >= total && dirs.shape(0) >= total, "ao_rays: ray buffers too small");
        nb::gil_scoped_release release;
        ao_rays(points.data(), normals.data(), keys.data(), n, k, origins.data(), dirs.data(), threads);
      },
      "points"_a, "normals"_a, "keys"_a, "k"_a, "origins"_a, "dirs"_a, "threads"_a = 2,
      "k cosine-weighted AO rays per point (float32 origins, directions) into the first points * k rows "
      "of the buffers, seeded by the pixel keys.");
  m.def(
      "light_rays",
      [](Pts points, Nrm normals, Keys keys, int k, std::array<double, 3> center, double radius, Out3 origins,
         Out3 dirs, Out<float> far, Out<uint8_t> front, int threads) {
        size_t n = points.shape(0);
        require(normals.shape(0) == n && keys.shape(0) == n && k >= 0, "light_rays: sizes disagree");
        size_t total = n * size_t(k);
        require(origins.shape(0) >= total && dirs.shape(0) >= total && far.shape(0) >= total &&
                    front.shape(0) >= total,
                "light_rays: ray buffers too small");
        nb::gil_scoped_release release;
        light_rays(points.data(), normals.data(), keys.data(), n, k, center.data(), radius, origins.data(),
                   dirs.data(), far.data(), front.data(), threads);
      },
      "points"_a, "normals"_a, "keys"_a, "k"_a, "center"_a, "radius"_a, "origins"_a, "dirs"_a, "far"_a,
      "front"_a, "threads"_a = 2,
      "k rays per point to uniform points on a spherical light (origins, unit directions, distances, "
      "in-front mask) into the first points * k rows of the buffers.");

  m.def(
      "upsample",
      [](In<float, nb::ndim<2>> f, In<int32_t, nb::shape<-1, 4>> key, size_t n, size_t m, size_t normal,
         bool force, In<int32_t> cluster_chart, In<int32_t> chart_map, In<int64_t> look_off,
         In<int32_t> look_w, In<int32_t> look_h, size_t uv, double min_cos, double max_slope, size_t pos,
         size_t facet, std::optional<In<float, nb::shape<-1, 8>>> uv_jacobian, double max_texels, size_t ao,
         double max_contrast) {
        size_t width = f.shape(1);
        require(n >= 1 && m >= 1 && f.shape(0) == n * m && key.shape(0) == n * m &&
                    (width == 0 || normal + 3 <= width),
                "upsample: sizes disagree");
        ChartCheck check;
        size_t L = look_off.shape(0);
        if (L && width > 0) {
          require(look_w.shape(0) == L && look_h.shape(0) == L && uv + 2 <= width,
                  "upsample: chart maps disagree");
          for (size_t l = 0; l < L; ++l) {
            int64_t o = look_off.data()[l], w = look_w.data()[l], h = look_h.data()[l];
            require(o >= 0 && w >= 0 && h >= 0 && o + w * h <= int64_t(chart_map.shape(0)),
                    "upsample: chart map out of range");
          }
          check = {cluster_chart.data(),
                   cluster_chart.shape(0),
                   chart_map.data(),
                   look_off.data(),
                   look_w.data(),
                   look_h.data(),
                   L,
                   uv};
        }
        GeomCheck geom;
        if (width > 0 && min_cos >= -1.0) {  // below -1 (the default): no geometry check
          require(pos + 3 <= width && facet + 3 <= width, "upsample: geometry columns out of range");
          geom = {true, pos, normal, float(min_cos), float(max_slope), facet};
          if (uv_jacobian && uv_jacobian->shape(0) > 0) {
            require(uv + 2 <= width, "upsample: UV columns out of range");
            geom.uv_jacobian = uv_jacobian->data();
            geom.n_tris = uv_jacobian->shape(0);
            geom.uv = uv;
            geom.max_texels = float(max_texels);
          }
          if (max_contrast >= 0.0) {
            require(ao + 2 <= width, "upsample: AO and shadow columns out of range");
            geom.ao = ao;
            geom.max_contrast = float(max_contrast);
          }
        }
        size_t total = (2 * n - 1) * (2 * m - 1);
        // zeroed: upsample writes no miss's floats, so a level's background rows are never touched
        Zeroed<float> cf = zeroed<float>(total * width);
        std::unique_ptr<int32_t[]> ck(new int32_t[total * 4]);
        std::vector<int8_t> kinds(total, 2);
        {
          nb::gil_scoped_release release;
          upsample(f.data(), key.data(), n, m, width, normal, force, cf.get(), ck.get(), kinds.data(), check,
                   geom);
        }
        return nb::make_tuple(to_numpy(std::move(cf), {total, width}),
                              to_numpy(std::move(ck), {total, size_t(4)}),
                              to_numpy(std::move(kinds), {total}));
      },
      "f"_a, "key"_a, "n"_a, "m"_a, "normal"_a, "force"_a, "cluster_chart"_a, "chart_map"_a, "look_off"_a,
      "look_w"_a, "look_h"_a, "uv"_a = 0, "min_cos"_a = -2.0, "max_slope"_a = 1.0, "pos"_a = 0, "facet"_a = 0,
      "uv_jacobian"_a = nb::none(), "max_texels"_a = 0.5, "ao"_a = 0, "max_contrast"_a = -1.0,
      "One I-Render pass from an (n, m) level: (floats, keys, kinds 0 reused / 1 interpolated / 2 to "
      "evaluate); an interpolated UV off its cluster's chart (chart maps per look) is evaluated, and so is a "
      "sample whose hit neighbours' normals differ by more than acos(min_cos) or lie off each other's "
      "facet planes by more than max_slope (positions at column pos, geometric normals of any length at "
      "column facet; min_cos -2: no geometry check); with uv_jacobian ((T, 8) per triangle: its UV map's "
      "2 x 3 derivative and texture size, see RenderScene.uv_jacobian) and keys naming triangles + 1, "
      "neighbours on different triangles whose UVs differ from what either map predicts by more than "
      "max_texels texels are evaluated between; with max_contrast >= 0, so are hit neighbours whose lighting "
      "(0.3 AO + 0.9 (1 - shadow))^(1/2.2), AO at column ao and the shadow ratio next to it, differs by more "
      "than max_contrast.");

  m.def(
      "lighting_between",
      [](In<float, nb::ndim<2>> f, In<int32_t, nb::shape<-1, 4>> key, size_t n, size_t m, In<int64_t> samples,
         In<float, nb::ndim<2>> sample_f, In<int32_t, nb::shape<-1, 4>> sample_key,
         std::optional<In<int64_t>> region, size_t min_neighbours, double min_cos, double max_slope,
         size_t pos, size_t normal, size_t facet, size_t ao, double max_contrast, size_t min_shadow) {
        size_t width = f.shape(1), count = samples.shape(0), sw = sample_f.shape(1);
        require(n >= 1 && m >= 1 && f.shape(0) == n * m && key.shape(0) == n * m,
                "lighting_between: sizes disagree");
        check_rows(count, "lighting_between: sample rows disagree", sample_f, sample_key);
        size_t cols = std::max({pos, normal, facet}) + 3;
        require(cols <= width && cols <= sw && ao + 2 <= width, "lighting_between: columns out of range");
        check_index_range(samples.data(), count, (2 * n - 1) * (2 * m - 1),
                          "lighting_between: sample out of range");
        GeomCheck geom{true, pos, normal, float(min_cos), float(max_slope), facet};
        geom.ao = ao;
        geom.max_contrast = float(max_contrast);
        std::vector<uint8_t> ok(count);
        std::unique_ptr<float[]> ratios(new float[2 * count]);
        {
          nb::gil_scoped_release release;
          lighting_between(f.data(), key.data(), n, m, width, samples.data(), count, sample_f.data(), sw,
                           sample_key.data(), region ? region->data() : nullptr,
                           region ? region->shape(0) : 0, min_neighbours, geom, ok.data(), ratios.get(),
                           min_shadow);
        }
        return nb::make_tuple(to_numpy(std::move(ok), {count}),
                              to_numpy(std::move(ratios), {count, size_t(2)}));
      },
      "f"_a, "key"_a, "n"_a, "m"_a, "samples"_a, "sample_f"_a, "sample_key"_a, "region"_a = nb::none(),
      "min_neighbours"_a = 2, "min_cos"_a = 1.0, "max_slope"_a = 0.0, "pos"_a = 0, "normal"_a = 3,
      "facet"_a = 6, "ao"_a = 11, "max_contrast"_a = 0.06, "min_shadow"_a = 0,
      "Which of the AO and shadow ratios (columns ao, ao + 1) of new samples (rows of the (2n-1) x (2m-1) "
      "level from the (n, m) level f, key) whose first hits are sample_f, sample_key may come from their "
      "previous-level neighbours, and those ratios: (ok uint8: 3 both, 1 the AO ratio alone, 2 the shadow "
      "ratio alone, 0 neither; (count, 2) means over the qualifying neighbours). A neighbour qualifies when "
      "hit, in the sample's region (region[cluster]) and with no crease (normals beyond acos(min_cos)) or "
      "depth step (the chord beyond max_slope of either facet plane) between it and the sample, and for the "
      "shadow ratio lit as the sample; both terms with min_neighbours distinct lit-alike ones whose lighting "
      "(0.3 AO + 0.9 (1 - shadow))^(1/2.2) differs by at most max_contrast, one term alone when "
      "min_neighbours "
      "qualifying ones differ by at most that in the lighting that term gives beside the other's darkest "
      "value among them (full shadow for an unlit sample); for the shadow ratio alone min_shadow (0: "
      "min_neighbours) lit-alike ones suffice when their ratios are 0 or 1 and no hit neighbour is lit "
      "otherwise.");

  auto attributes = [](auto corners, In<int64_t> tri, In<float> u, In<float> v, int threads) {
    size_t n = tri.shape(0), k = corners.shape(2);
    require(corners.shape(1) == 3, "hit_attributes: corners must be (T, 3, k)");
    check_rows(n, "hit_attributes: tri, u and v disagree in length", u, v);
    check_index_range(tri.data(), n, corners.shape(0), "hit_attributes: triangle out of range");
    std::unique_ptr<double[]> out(new double[n * k]);
    {
      nb::gil_scoped_release release;
      hit_attributes(corners.data(), k, tri.data(), u.data(), v.data(), n, out.get(), threads);
    }
    return to_numpy(std::move(out), {n, k});
  };
  const char *attributes_doc =
      "(n, k) float64: (1 - u - v) a + u b + v c of the (T, 3, k) corners a, b, c of triangles tri, in "
      "numpy's order of operations (((1 - u) - v) a + u b) + v c.";
  m.def(
      "hit_attributes",
      [attributes](In<float, nb::ndim<3>> corners, In<int64_t> tri, In<float> u, In<float> v, int threads) {
        return attributes(corners, tri, u, v, threads);
      },
      "corners"_a, "tri"_a, "u"_a, "v"_a, "threads"_a = 2, attributes_doc);
  m.def(
      "hit_attributes",
      [attributes](In<double, nb::ndim<3>> corners, In<int64_t> tri, In<float> u, In<float> v, int threads) {
        return attributes(corners, tri, u, v, threads);
      },
      "corners"_a, "tri"_a, "u"_a, "v"_a, "threads"_a = 2, attributes_doc);

  m.def(
      "screen_cover",
      [](In<double, nb::shape<-1, 3, 3>> corners, std::array<double, 3> eye, std::array<double, 3> forward,
         std::array<double, 3> right, std::array<double, 3> up, double tan, double aspect, size_t width,
         size_t height) {
        size_t t = corners.shape(0);
        require(width >= 1 && height >= 1 && width <= 65536 && height <= 65536,
                "screen_cover: image size out of range");
        require(std::isfinite(tan) && tan > 0 && std::isfinite(aspect) && aspect > 0,
                "screen_cover: tan and aspect must be positive");
        for (size_t i = 0; i < 9 * t; ++i)
          require(std::isfinite(corners.data()[i]), "screen_cover: corners must be finite");
        PinholeView view;
        for (int c = 0; c < 3; ++c)
          view.eye[c] = eye[c], view.forward[c] = forward[c], view.right[c] = right[c], view.up[c] = up[c];
        view.tan = tan, view.aspect = aspect, view.width = width, view.height = height;
        std::unique_ptr<uint8_t[]> cover(new uint8_t[width * height]());
        {
          nb::gil_scoped_release release;
          screen_cover(view, corners.data(), t, cover.get());
        }
        return to_numpy(std::move(cover), {height, width});
      },
      "corners"_a, "eye"_a, "forward"_a, "right"_a, "up"_a, "tan"_a, "aspect"_a, "width"_a, "height"_a,
      "(height, width) uint8: 1 where a pixel centre lies within a pixel of a (T, 3, 3) triangle's projected "
      "bounding rectangle (every pixel when one reaches the eye's plane), so the primary ray of a 0 pixel "
      "hits "
      "nothing; the pinhole of first_prims (right, up, forward orthonormal).");

  // The sample records' fields are read in place (I-Render's are strided views of its pyramid).
  using Field3 = nb::ndarray<const float, nb::shape<-1, 3>, nb::device::cpu>;
  using Field1 = nb::ndarray<const float, nb::ndim<1>, nb::device::cpu>;
  m.def(
      "lambert",
      [](Out<float, nb::shape<-1, 4>> out, In<int64_t> hit, Field3 albedo, Field3 color, Field3 pos,
         Field3 normal, Field1 ao, Field1 shadow, std::array<double, 3> light, double ambient, double key,
         int threads, std::optional<std::array<float, 4>> background) {
        size_t n = out.shape(0), m = hit.shape(0);
        check_rows(m, "lambert: albedo rows disagree", albedo);
        check_rows(n, "lambert: record fields disagree in length", color, pos, normal, ao, shadow);
        check_index_range(hit.data(), m, n, "lambert: row out of range");
        if (background)
          for (size_t k = 1; k < m; ++k)
            require(hit.data()[k - 1] < hit.data()[k], "lambert: rows must ascend to fill the background");
        auto field = [](auto &a, bool matrix) {
          return Field{a.data(), int64_t(a.stride(0)), matrix ? int64_t(a.stride(1)) : 0};
        };
        Field fb = field(albedo, true), fc = field(color, true), fp = field(pos, true);
        Field fn = field(normal, true), fa = field(ao, false), fs = field(shadow, false);
        std::array<float, 4> bg = background.value_or(std::array<float, 4>{});
        {
          nb::gil_scoped_release release;
          lambert(m, hit.data(), fb, fc, fp, fn, fa, fs, light.data(), ambient, key, out.data(), n,
                  background ? bg.data() : nullptr, threads);
        }
      },
      "out"_a, "hit"_a, "albedo"_a, "color"_a, "pos"_a, "normal"_a, "ao"_a, "shadow"_a, "light"_a,
      "ambient"_a, "key"_a, "threads"_a = 2, "background"_a = nb::none(),
      "Lambert shading of the record rows `hit` into `out` (strided record fields and albedo rows read in "
      "place: a row stride of 0 is one colour for all); with `background` (RGBA) every other row of out "
      "is that colour (`hit` ascending).");
}

}  // namespace suture
