"""The Traveler's Map (thesis 3.3): a security border of quads outside every chart along its seams,
rasterized so each border texel references the seam transformation that carries it into the twin chart,
plus the inside/outside mask."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture import _native
from suture.pipeline.core.model import Mesh
from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.texels import coverage


@dataclass
class TravelersMap:
    """``seam[j, i]``: -1, or 2 * pair + side of the seam instance whose border holds texel (i, j)."""

    seam: np.ndarray
    inside: np.ndarray
    pairs: SeamPairs
    border: int

    @property
    def size(self) -> tuple[int, int]:
        return int(self.seam.shape[1]), int(self.seam.shape[0])

    def travel(self, uv: np.ndarray, direction: np.ndarray | None = None):
        """Points in a security border mapped into the twin chart (others unchanged); also returns which moved."""
        w, h = self.size
        uv = np.asarray(uv, float)
        i = np.clip((uv[:, 0] * w).astype(np.int64), 0, w - 1)
        j = np.clip(((1.0 - uv[:, 1]) * h).astype(np.int64), 0, h - 1)
        ref = self.seam[j, i]
        moved = ref >= 0
        out = uv.copy()
        dout = None if direction is None else np.asarray(direction, float).copy()
        if moved.any():
            # the 2 x 3 affine part of T(s -> s') at 2 * pair, of T(s' -> s) at 2 * pair + 1: one
            # gather per point instead of both directions' 3 x 3 matrices and a choice between them
            both = np.stack([self.pairs.matrices(True), self.pairs.matrices(False)], 1)
            m = both[:, :, :2, :].reshape(-1, 6)[ref[moved]]  # (n, 6): row-major 2 x 3
            u, v = uv[moved, 0], uv[moved, 1]
            out[moved, 0] = m[:, 0] * u + m[:, 1] * v + m[:, 2]
            out[moved, 1] = m[:, 3] * u + m[:, 4] * v + m[:, 5]
            if dout is not None:
                du, dv = dout[moved, 0], dout[moved, 1]
                dout[moved, 0] = m[:, 0] * du + m[:, 1] * dv
                dout[moved, 1] = m[:, 3] * du + m[:, 4] * dv
        return out, dout, moved


def _outward(a: np.ndarray, b: np.ndarray, third: np.ndarray) -> np.ndarray:
    d = b - a
    n = np.stack([d[:, 1], -d[:, 0]], 1)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    inward = np.einsum("ij,ij->i", n, third - a) > 0
    return np.where(inward[:, None], -n, n)


def build(
    mesh: Mesh,
    width: int,
    height: int,
    uv_set: str = "st",
    border: int = 2,
    pairs: SeamPairs | None = None,
    inside: np.ndarray | None = None,
) -> TravelersMap:
    """Security-border quads (border texels wide) on both instances of every seam, with endpoint normals
    averaged over the seam instances meeting at that UV point, rasterized outside the charts.
    ``pairs`` and ``inside`` (the texel centres the charts cover), when the caller has them already
    (a SewingTable of the same mesh, UV set and size), are not computed again."""
    pairs = seam_pairs(mesh, uv_set) if pairs is None else pairs
    st = mesh.uv_sets[uv_set].corners().reshape(-1, 3, 2)
    inside = coverage(st, width, height) if inside is None else inside
    if not len(pairs):  # no seams: no security border
        return TravelersMap(
            seam=np.full((height, width), -1, np.int32), inside=inside, pairs=pairs, border=border
        )
    a = np.concatenate([pairs.a0, pairs.a1])
    b = np.concatenate([pairs.b0, pairs.b1])
    faces = np.concatenate([pairs.f0, pairs.f1])
    tri = st[faces]
    # the face's corner that is not on the edge
    match_a = np.all(np.isclose(tri, a[:, None, :], atol=0), axis=2)
    match_b = np.all(np.isclose(tri, b[:, None, :], atol=0), axis=2)
    third = tri[np.arange(len(tri)), np.argmax(~(match_a | match_b), axis=1)]
    n = _outward(a, b, third)
    # Average the normals of the instances meeting at each UV point (the chart's seam vertices).
    pts = np.concatenate([a, b])
    keys, inverse = np.unique(pts, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    acc = np.zeros((len(keys), 2))
    np.add.at(acc, inverse, np.concatenate([n, n]))
    acc /= np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)
    na, nb = acc[inverse[: len(a)]], acc[inverse[len(a) :]]
    px = np.array([width, height], float)
    step = border / px  # one texel in UV units per axis, times the border width
    quads = np.stack([a, b, b + nb * step, a + na * step], 1)  # (2E, 4, 2) in st
    xy = np.empty_like(quads)
    xy[..., 0] = quads[..., 0] * width
    xy[..., 1] = (1.0 - quads[..., 1]) * height
    tris = np.concatenate([xy[:, [0, 1, 2]], xy[:, [0, 2, 3]]])
    ids = _native.rasterize_ids(np.ascontiguousarray(tris), width, height)
    border_texel = (ids >= 0) & ~inside
    instance = ids[border_texel] % len(a)  # pairs' side-0 instances first, then their side 1
    seam = np.full((height, width), -1, np.int32)
    seam[border_texel] = 2 * (instance % len(pairs)) + (instance >= len(pairs))
    return TravelersMap(seam=seam, inside=inside, pairs=pairs, border=border)


def build_shared(
    meshes: list[Mesh], width: int, height: int, uv_set: str = "st", border: int = 2
) -> TravelersMap:
    """The Traveler's Map of a texture several meshes read: every mesh's security border (its seam
    ids offset past the meshes' before it), none on a texel some mesh's chart covers."""
    if len(meshes) == 1:
        return build(meshes[0], width, height, uv_set, border)
    parts = [build(m, width, height, uv_set, border) for m in meshes]
    seam = np.full((height, width), -1, np.int32)
    inside = np.zeros((height, width), bool)
    offset = 0
    for t in parts:
        free = (t.seam >= 0) & (seam < 0)
        seam[free] = t.seam[free] + 2 * offset
        inside |= t.inside
        offset += len(t.pairs)
    seam[inside] = -1
    pairs = SeamPairs.concat(
        [t.pairs for t in parts],
        [len(m.triangles) for m in meshes],
        [len(m.points) for m in meshes],
    )
    return TravelersMap(seam=seam, inside=inside, pairs=pairs, border=border)
