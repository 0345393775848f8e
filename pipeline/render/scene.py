"""What the renderer needs of an asset: world-space triangles, corner attributes, cluster ids, materials."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from suture import _native
from suture.pipeline.core.arrays import unique_rows_inverse
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.images import read_texture
from suture.pipeline.core.model import Asset
from suture.pipeline.core.sampling import bilinear, srgb_table, srgb_to_linear
from suture.pipeline.core.topology import chart_ids


@dataclass
class Look:
    """A material as the renderer shades it: base colour factor times (linear) texture."""

    factor: np.ndarray
    # (H, W, 3) sRGB-encoded texture as read (8-bit codes, or floats), row 0 at the top of the file
    image: np.ndarray | None = None
    wrap: tuple[str, str] = ("repeat", "repeat")
    continuity: object | None = None  # the mesh's seams.ContinuityMap, when the asset stores one

    @cached_property
    def texture(self) -> np.ndarray | None:
        """(H, W, 3) linear float32 texture, made on first use: plain bilinear lookups of 8-bit codes
        read them through the sRGB table instead (a render's process spares a float pass over the
        texture and its memory, the same values)."""
        return None if self.image is None else srgb_to_linear(self.image)

    def albedo(self, uv: np.ndarray) -> np.ndarray:
        """Texture lookup at st (v up), pixel centres at ((i+0.5)/W, 1-(j+0.5)/H): through the
        continuity map (seamless across UV seams) when there is one, plain bilinear otherwise."""
        if self.image is None:
            return np.broadcast_to(self.factor[:3], (len(uv), 3)).astype(np.float32)
        if self.continuity is not None:
            return (self.continuity.sample(uv, self.texture, self.wrap) * self.factor[:3]).astype(
                np.float32
            )
        if self.image.dtype == np.uint8:
            texels = bilinear(self.image, uv, self.wrap, srgb_table())
        else:
            texels = bilinear(self.texture, uv, self.wrap)
        return (texels * self.factor[:3]).astype(np.float32)


@dataclass
class RenderScene:
    """Triangles in world space with per-corner normals/UVs/colors and per-triangle cluster ids."""

    tri: np.ndarray  # (T, 3, 3) float64
    normals: np.ndarray  # (T, 3, 3) float32, unit
    uv: np.ndarray  # (T, 3, 2) float64 (zeros where none)
    colors: np.ndarray | None  # (T, 3, 3) or None
    cluster: np.ndarray  # (T,) int64: the regions I-Render interpolates within (see from_asset)
    look_of: np.ndarray  # (T,) int64 index into looks
    looks: list[Look]
    clusters_from_asset: bool
    # what charts_of reads: (UVs, looks, clusters, (T, 2) chart and mesh of each triangle); None: no check
    chart_inputs: tuple | None = None
    # (clusters,) int64: the asset's cluster (and mesh) each render cluster lies in, the region whose
    # samples share their lighting's criteria (see irender.LIGHTING_PASSES); None: the render clusters
    lighting_region: np.ndarray | None = None
    bounds: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        p = self.tri.reshape(-1, 3)
        # a column at a time: numpy reduces an (N, 3) array along its rows 20x slower (22 ms for the
        # 100K-triangle torus' corners, 1 ms so)
        self.bounds = (
            np.array([p[:, k].min() for k in range(3)], p.dtype),
            np.array([p[:, k].max() for k in range(3)], p.dtype),
        )

    @cached_property
    def uv_jacobian(self) -> np.ndarray:
        """(T, 8) float32 per triangle: the 2 x 3 derivative of its UVs along world positions in its
        plane (row-major), then its look's texture width and height (0 untextured or degenerate: not
        checked). I-Render's geometry check holds an interpolated UV to it: the UVs of two samples on
        different triangles differ as either triangle's map predicts, within a fraction of a texel. No
        rows when nothing is textured (no check); only textured triangles' maps are computed."""
        size = np.zeros((len(self.tri), 2))
        for k, look in enumerate(self.looks):
            if look.image is not None:
                size[self.look_of == k] = (look.image.shape[1], look.image.shape[0])
        textured = np.flatnonzero(size[:, 0] > 0)
        out = np.zeros((len(self.tri) if len(textured) else 0, 8), np.float32)
        if not len(textured):
            return out
        t, uv = self.tri[textured].astype(np.float64), self.uv[textured]
        e = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], 2)  # (T, 3, 2)
        duv = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], 2)  # (T, 2, 2)
        g = np.einsum("tki,tkj->tij", e, e)  # E^T E
        det = g[:, 0, 0] * g[:, 1, 1] - g[:, 0, 1] * g[:, 1, 0]
        ok = det > 1e-24 * np.maximum(g[:, 0, 0] * g[:, 1, 1], 1e-300)
        inv = np.zeros_like(g)
        d = np.where(ok, det, 1.0)
        inv[:, 0, 0], inv[:, 1, 1] = g[:, 1, 1] / d, g[:, 0, 0] / d
        inv[:, 0, 1], inv[:, 1, 0] = -g[:, 0, 1] / d, -g[:, 1, 0] / d
        jac = duv @ inv @ e.transpose(0, 2, 1)  # (T, 2, 3): Duv (E^T E)^-1 E^T
        sz = size[textured]
        sz[~ok | ~np.isfinite(jac).all(axis=(1, 2))] = 0
        out[textured] = np.concatenate([np.nan_to_num(jac).reshape(-1, 6), sz], 1)
        return out

    def uv_triangles(self) -> int:
        """Textured triangles whose UV maps ``uv_jacobian`` computes (0 once built)."""
        if "uv_jacobian" in self.__dict__:
            return 0
        textured = [k for k, look in enumerate(self.looks) if look.image is not None]
        return int(np.isin(self.look_of, textured).sum()) if textured else 0

    @cached_property
    def chart_check(self) -> tuple:
        """(cluster chart, chart maps, look offsets, widths, heights), see ``charts_of``; built when an
        I-Render pass first interpolates (rasterizing every textured look's charts costs about 0.3
        ray-equivalents a texel, which the reference never pays)."""
        if self.chart_inputs is None or all(k.image is None for k in self.looks):
            return charts_of_nothing()  # nothing textured: every chart is unchecked
        return charts_of(*self.chart_inputs, self.looks)

    def chart_texels(self) -> int:
        """Texels the chart check rasterizes (0 once built or when there is none)."""
        if self.chart_inputs is None or "chart_check" in self.__dict__:
            return 0
        return sum(k.image.shape[0] * k.image.shape[1] for k in self.looks if k.image is not None)

    @property
    def radius(self) -> float:
        lo, hi = self.bounds
        return max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)

    @classmethod
    def from_asset(cls, asset: Asset, continuity: dict | None = None) -> RenderScene:
        """``continuity``: {mesh prim path: seams.ContinuityMap} for meshes whose textures are sampled
        through their continuity map."""
        continuity = continuity or {}

        tris, norms, uvs, cols, clusters, look_of, charts, mesh_of = [], [], [], [], [], [], [], []
        looks: list[Look] = []
        cache: dict[int, int] = {}
        have_clusters = all("clusterId" in m.attributes for m in asset.meshes)
        have_colors = any(m.colors is not None for m in asset.meshes)
        base_id = 0
        drawn = [
            (index, part, mesh)
            for index, mesh in enumerate(asset.meshes)
            for part in mesh.by_material()  # one look per material its subsets draw
        ]
        for index, m, whole in drawn:
            for w in asset.placements(index):  # every instance is drawn
                pts = _placed(m.points, w)
                t = pts[m.triangles]
                tris.append(t)
                g = _cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
                g /= np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-30)
                if m.normals is not None:
                    nrm = (
                        m.normals.corners().reshape(-1, 3, 3).astype(np.float64)
                        @ np.linalg.inv(w[:3, :3]).T
                    )
                    nrm /= np.maximum(np.linalg.norm(nrm, axis=2, keepdims=True), 1e-30)
                else:
                    nrm = np.repeat(g[:, None, :], 3, axis=1)
                norms.append(nrm.astype(np.float32))
                # the UV set its base colour reads (a glTF TEXCOORD_1, a UsdTransform2d's), else st
                ref = asset.materials[m.material].base_color if m.material >= 0 else None
                uv_name = ref.uv_set if ref is not None and ref.uv_set in m.uv_sets else "st"
                uv = m.uv_sets.get(uv_name) or next(iter(m.uv_sets.values()), None)
                uvs.append(
                    uv.corners().reshape(-1, 3, 2) if uv is not None else np.zeros((len(t), 3, 2))
                )
                if have_colors:
                    c = (
                        m.colors.corners()[:, :3].reshape(-1, 3, 3)
                        if m.colors is not None
                        else np.ones((len(t), 3, 3))
                    )
                    cols.append(c.astype(np.float32))
                if have_clusters:
                    clusters.append(
                        m.attributes["clusterId"].corners().reshape(-1)[::3].astype(np.int64)
                    )
                else:
                    clusters.append(np.arange(len(t), dtype=np.int64) + base_id)
                    base_id += len(t)
                # the mesh's continuity map is of its own material's texture, on the set it reads
                cmap = continuity.get(m.path) if m.material == whole.material else None
                if cmap is not None and cmap.uv_set != uv_name:
                    cmap = None
                key = m.material if cmap is None else (m.material, m.path)
                if key not in cache:
                    look = Look(factor=np.array([0.8, 0.8, 0.8, 1.0], dtype=np.float32))
                    if m.material >= 0:
                        mat = asset.materials[m.material]
                        look.factor = np.asarray(mat.base_color_factor, dtype=np.float32)
                        tex = (
                            None
                            if mat.base_color is None
                            else asset.textures[mat.base_color.texture]
                        )
                        if tex is not None and not tex.missing:  # missing: its factor alone
                            # linearized by table; the colour as the file holds it (OpenImageIO
                            # premultiplies by alpha, which the renderer does not use: opacity maps
                            # packed into the alpha darkened the albedo)
                            img = read_texture(tex, keep_8bit=True, straight_alpha=True)
                            look.image = np.ascontiguousarray(
                                img[..., :3] if img.shape[2] >= 3 else np.repeat(img[..., :1], 3, 2)
                            )
                            look.wrap = (
                                mat.base_color.sampler.wrap_s,
                                mat.base_color.sampler.wrap_t,
                            )
                            if cmap is not None and look.image.shape[:2] == (
                                cmap.height,
                                cmap.width,
                            ):
                                look.continuity = cmap
                    cache[key] = len(looks)
                    looks.append(look)
                look_of.append(np.full(len(t), cache[key], dtype=np.int64))
                textured = uv is not None and looks[cache[key]].image is not None
                charts.append(chart_ids(m, uv)[1].astype(np.int64) if textured else np.full(len(t), -1, np.int64))  # fmt: skip
                mesh_of.append(np.full(len(t), len(mesh_of), np.int64))
        # UVs of different charts or materials are unrelated, so interpolating them gives texels of
        # neither: a cluster is split where its triangles change mesh, chart or look.
        region = np.stack(
            [np.concatenate(clusters), np.concatenate(look_of), np.concatenate(charts),
             np.concatenate(mesh_of)], 1
        )  # fmt: skip
        cluster = unique_rows_inverse(region).astype(np.int64)
        # the asset's clusters group triangles by visibility, orientation and material, the criteria of
        # the lighting; the splits by chart and look concern the texture only
        lit_region = unique_rows_inverse(region[:, [0, 3]])
        lighting_region = np.zeros(int(cluster.max()) + 1 if len(cluster) else 0, np.int64)
        lighting_region[cluster] = lit_region.reshape(-1)
        uv_all, look_all = np.concatenate(uvs), np.concatenate(look_of)
        tri = np.concatenate(tris)
        top = float(np.abs(tri).max(initial=0.0))
        if not top <= FLOAT32_MAX:  # Embree's geometry is float32
            raise InputError(
                f"world-space positions of up to {top:.3g} exceed float32's range, which the "
                "renderer's geometry is in",
                asset.source or Path(asset.name),
            )
        return cls(
            tri=tri,
            normals=np.concatenate(norms),
            uv=uv_all,
            colors=np.concatenate(cols) if have_colors else None,
            cluster=cluster,
            look_of=look_all,
            looks=looks,
            clusters_from_asset=have_clusters,
            chart_inputs=(uv_all, look_all, cluster, region[:, 2:]),
            lighting_region=lighting_region,
        )


FLOAT32_MAX = float(np.finfo(np.float32).max)

# OpenBLAS computes a product of more than 262,144 multiply-adds on every core, and its threads then
# spin for a while waiting for more work: a 100K-triangle torus' 50K points placed in one product kept
# a core busy for about 0.2 s of the render that followed (its rays' threads and the BVH build's).
GEMM_ROWS = 16384  # 16,384 points by a 4 x 4 matrix: within the calling thread's share


def _placed(points: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N, 3) points placed by the row-major 4 x 4 ``w``: the product of the homogeneous points and ``w``
    in blocks of at most ``GEMM_ROWS`` rows, on the calling thread. The blocks are of equal size (to a
    row), never a few rows, which numpy would multiply as vectors: the same bits as one product."""
    h = np.c_[points, np.ones(len(points))]
    out = np.empty((len(h), 4))
    cuts = np.linspace(0, len(h), -(-len(h) // GEMM_ROWS) + 1).round().astype(int)
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        np.matmul(h[a:b], w, out=out[a:b])
    return out[:, :3]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (N, 3) arrays: np.cross's arithmetic (the same bits) in a fifth of its
    time, without its temporaries."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def charts_of_nothing() -> tuple:
    """The chart check turned off."""
    return (np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int64),
            np.zeros(0, np.int32), np.zeros(0, np.int32))  # fmt: skip


def charts_of(
    uv: np.ndarray, look_of: np.ndarray, cluster: np.ndarray, chart: np.ndarray, looks
) -> tuple:
    """What I-Render needs to keep interpolated UVs on their chart: (chart of each cluster, -1 where
    unchecked; every textured look's chart map, each texel centre's chart or -1, flattened; each look's
    offset into it, width and height, 0 for untextured looks). ``chart``: (T, 2) each triangle's
    mesh-local chart (-1 untextured) and mesh. Charts reaching outside the unit square (tiled by
    wrapping) are not checked."""
    gchart = unique_rows_inverse(chart).astype(np.int32)
    gchart[chart[:, 0] < 0] = -1
    outside = np.zeros(gchart.max() + 2 if len(gchart) else 1, bool)
    off_square = ((uv < -1e-6) | (uv > 1 + 1e-6)).any(axis=(1, 2))
    outside[gchart[off_square] + 1] = True
    cluster_chart = np.full(int(cluster.max()) + 1 if len(cluster) else 0, -1, np.int32)
    cluster_chart[cluster] = np.where(outside[gchart + 1], -1, gchart)
    maps, off, ws, hs, at = [], [], [], [], 0
    for k, look in enumerate(looks):
        sel = np.flatnonzero((look_of == k) & (gchart >= 0))
        if look.image is None or not len(sel):
            off.append(at), ws.append(0), hs.append(0)
            continue
        h, w = look.image.shape[:2]
        xy = np.stack([uv[sel, :, 0] * w, (1.0 - uv[sel, :, 1]) * h], -1)
        face, _ = _native.rasterize(np.ascontiguousarray(xy, np.float64), w, h)
        maps.append(
            np.where(face >= 0, gchart[sel][np.maximum(face, 0)], -1).astype(np.int32).reshape(-1)
        )
        off.append(at), ws.append(w), hs.append(h)
        at += w * h
    return (cluster_chart, np.concatenate(maps) if maps else np.zeros(0, np.int32),
            np.array(off, np.int64), np.array(ws, np.int32), np.array(hs, np.int32))  # fmt: skip
