"""Sewing the Seams (thesis 3.4), shared triangulation: for every seam pair, the trustworthy texel centers
of both charts near the seam, the twin's carried across by T(s' -> s), triangulated once in s's texture
space. A point on either instance is located in that one triangulation (the twin's after T(s' -> s)), so
both sides interpolate the same three texel values with the same barycentrics: the filter is continuous
across the seam. Away from seams the sampler is plain bilinear.

Not yet here: the non-shared triangulation at seam vertices (corners where several charts meet use the
nearest seam's triangulation), the sidecar files, mips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay
from suture.pipeline.core.model import Mesh
from suture.pipeline.render.scene import bilinear
from suture.pipeline.seams.measure import coverage
from suture.pipeline.seams.pairs import SeamPairs, seam_pairs

RADIUS = 2.0  # texels: texel centers this close to a seam instance join its triangulation
BAND = 1.5  # texels: points this close to a seam are filtered by the sewing triangles


@dataclass
class Sewing:
    """One seam pair's triangulation in side-0 texture space; vertex k is texel ``texel[k]`` (row, column)."""

    tri: Delaunay
    texel: np.ndarray  # (n, 2) int: (j, i) of each vertex's texel in the image


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, parameter) of points p (n, 2) to segments a-b (e, 2): arrays (n, e)."""
    ab = b - a
    t = (
        np.einsum("ned,ed->ne", p[:, None, :] - a[None], ab)
        / np.maximum((ab * ab).sum(1), 1e-300)[None]
    )
    t = np.clip(t, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - q, axis=2), t


class ContinuityMap:
    """A continuous filter of textures on one mesh's atlas (width x height texels)."""

    def __init__(self, mesh: Mesh, width: int, height: int, uv_set: str = "st") -> None:
        self._mesh, self._uv_set = mesh, uv_set
        self.width, self.height = width, height
        self.pairs: SeamPairs = seam_pairs(mesh, uv_set)
        st = mesh.uv_sets[uv_set].corners()
        self.inside = coverage(st, width, height)
        self.scale = np.array([width, height], float)
        back = self.pairs.matrices(False)  # T(s' -> s)
        self.sewings: list[Sewing | None] = [self._sew(k, back[k]) for k in range(len(self.pairs))]

    def _near_texels(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inside texels (j, i) whose centers are within RADIUS texels of the UV segment a-b."""
        pa, pb = a * self.scale, b * self.scale
        lo = np.floor(np.minimum(pa, pb) - RADIUS - 1).astype(int)
        hi = np.ceil(np.maximum(pa, pb) + RADIUS + 1).astype(int)
        i = np.arange(max(lo[0], 0), min(hi[0], self.width))
        jv = np.arange(
            max(self.height - hi[1], 0), min(self.height - lo[1], self.height)
        )  # rows from the top
        if not len(i) or not len(jv):
            return np.zeros(0, int), np.zeros(0, int)
        rows, cols = np.meshgrid(jv, i, indexing="ij")
        rows, cols = rows.ravel(), cols.ravel()
        keep = self.inside[rows, cols]
        rows, cols = rows[keep], cols[keep]
        centers = np.stack([cols + 0.5, self.height - (rows + 0.5)], 1)
        d, _ = _segment_distance(centers, pa[None], pb[None])
        near = d[:, 0] <= RADIUS
        return rows[near], cols[near]

    def _sew(self, k: int, back: np.ndarray) -> Sewing | None:
        pr = self.pairs
        j0, i0 = self._near_texels(pr.a0[k], pr.b0[k])
        j1, i1 = self._near_texels(pr.a1[k], pr.b1[k])
        own = np.stack([(i0 + 0.5) / self.width, 1.0 - (j0 + 0.5) / self.height], 1)
        twin = np.stack([(i1 + 0.5) / self.width, 1.0 - (j1 + 0.5) / self.height], 1)
        pts = np.concatenate([own, twin @ back[:2, :2].T + back[:2, 2]])
        texel = np.concatenate([np.stack([j0, i0], 1), np.stack([j1, i1], 1)])
        if len(pts) < 3:
            return None
        try:
            return Sewing(Delaunay(pts * self.scale), texel)
        except Exception:  # noqa: BLE001 - collinear or degenerate point sets: no sewing for this pair
            return None

    texture: np.ndarray | None = None
    wrap: tuple[str, str] = ("repeat", "repeat")

    @classmethod
    def load(cls, path, mesh: str | None = None, uv_set: str = "st") -> ContinuityMap:
        """The continuity map of a textured mesh of an asset (a prim path; optional with one textured mesh).

        It is built from the asset's geometry and base-colour texture (the sidecar files are later work).
        """
        from suture.pipeline import ingest
        from suture.pipeline.core.errors import InputError, UsageError
        from suture.pipeline.core.images import read_texture

        asset = ingest.load(path)
        textured = [
            m
            for m in asset.meshes
            if m.material >= 0
            and asset.materials[m.material].base_color is not None
            and uv_set in m.uv_sets
        ]
        if mesh is not None:
            textured = [m for m in textured if m.path == mesh or m.name == mesh]
        if not textured:
            raise InputError(
                f"no textured mesh{' ' + mesh if mesh else ''} with UV set '{uv_set}'", path
            )
        if len(textured) > 1:
            raise UsageError(
                f"several textured meshes; name one of: {', '.join(m.path or m.name for m in textured)}",
                path,
            )
        m = textured[0]
        ref = asset.materials[m.material].base_color
        img = read_texture(asset.textures[ref.texture])
        cmap = cls(m, img.shape[1], img.shape[0], uv_set)
        cmap.texture = img
        cmap.wrap = (ref.sampler.wrap_s, ref.sampler.wrap_t)
        return cmap

    def travelers(self, border: int = 2):
        """The Traveler's Map of this atlas (built once per border width)."""
        from suture.pipeline.seams.travelers import build

        if getattr(self, "_travelers", None) is None or self._travelers.border != border:
            self._travelers = build(self._mesh, self.width, self.height, self._uv_set, border)
        return self._travelers

    def travel(self, uv: np.ndarray, direction: np.ndarray | None = None):
        """Points (and directions) that left a chart, mapped onto the twin chart through the Traveler's Map."""
        out, d, _ = self.travelers().travel(uv, direction)
        return out, d

    def sample(self, uv: np.ndarray, texture=None, wrap=None) -> np.ndarray:
        """(N, C) filtered values: sewing triangles near seams, plain bilinear elsewhere.

        ``texture``: an array (rows from the top) or an image path; by default the asset's base colour.
        """
        if texture is None:
            if self.texture is None:
                from suture.pipeline.core.errors import UsageError

                raise UsageError("no texture: pass one, or use ContinuityMap.load")
            texture = self.texture
        elif not isinstance(texture, np.ndarray):
            from suture.pipeline.core.images import read_image

            texture = read_image(texture)
        wrap = wrap or self.wrap
        uv = np.asarray(uv, float)
        out = bilinear(texture, uv, wrap).astype(np.float64)
        if not len(self.pairs):
            return out.astype(np.float32)
        p = uv * self.scale
        d0, _ = _segment_distance(p, self.pairs.a0 * self.scale, self.pairs.b0 * self.scale)
        d1, _ = _segment_distance(p, self.pairs.a1 * self.scale, self.pairs.b1 * self.scale)
        d = np.concatenate([d0, d1], axis=1)
        nearest = np.argmin(d, axis=1)
        near = d[np.arange(len(p)), nearest] <= BAND
        pair = nearest % len(self.pairs)
        side = nearest // len(self.pairs)
        back, fwd = self.pairs.matrices(False), self.pairs.matrices(True)
        for k in np.unique(pair[near]):
            sew = self.sewings[int(k)]
            if sew is None:
                continue
            sel = np.nonzero(near & (pair == k))[0]
            q = uv[sel].copy()
            twin = side[sel] == 1
            q[twin] = q[twin] @ back[k][:2, :2].T + back[k][:2, 2]  # into side-0 space
            qs = q * self.scale
            simplex = sew.tri.find_simplex(qs)
            ok = simplex >= 0
            if (~ok).any():
                # Outside the triangulation (a seam's end at a chart corner): the mean of both instances'
                # bilinear values is the same seen from either side, so the filter stays continuous.
                q0 = q[~ok]
                q1 = q0 @ fwd[k][:2, :2].T + fwd[k][:2, 2]
                out[sel[~ok]] = 0.5 * (bilinear(texture, q0, wrap) + bilinear(texture, q1, wrap))
            if not ok.any():
                continue
            t = sew.tri.transform[simplex[ok]]
            b2 = np.einsum("nij,nj->ni", t[:, :2], qs[ok] - t[:, 2])
            bary = np.c_[b2, 1.0 - b2.sum(1)]
            verts = sew.tri.simplices[simplex[ok]]
            texel = sew.texel[verts]  # (m, 3, 2)
            values = texture[texel[..., 0], texel[..., 1]].astype(np.float64)  # (m, 3, C)
            out[sel[ok]] = np.einsum("mk,mkc->mc", bary, values)
        return out.astype(np.float32)
