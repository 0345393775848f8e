"""Seam pairs and their transformations T(s -> s') (thesis 3.3.1, Eq. 7).

Every 3D seam edge has two instances in texture space, s = (A, B) on one chart and s' = (A', B')
on the other, A and A' being the same 3D vertex. Eq. 7,
T(s -> s') = T x T_A x R(s -> s') x S(s -> s') x (-T_A), moves A to the origin, scales along the
edge by |s'| / |s| (longitudinal scale), rotates the edge's direction onto that of s', and
translates to A'. Points just outside a chart across s land just inside the twin chart across s'
when both charts keep the mesh's orientation; for a mirrored twin (3.7) the scale also reflects
across the edge, so travelling still lands inside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture import _native
from suture.pipeline.core.model import Mesh
from suture.pipeline.core.topology import seam_half_edges


@dataclass
class SeamPairs:
    """E seam edges as paired UV segments: side 0 (a0, b0) in face f0, side 1 (a1, b1) in face f1."""

    a0: np.ndarray
    b0: np.ndarray
    a1: np.ndarray
    b1: np.ndarray
    f0: np.ndarray
    f1: np.ndarray
    vertices: np.ndarray  # (E, 2) the 3D edge's vertex ids, in the order a, b
    mirrored: np.ndarray  # (E,) the two faces have opposite UV orientation (one chart is mirrored)

    def __len__(self) -> int:
        return len(self.f0)

    @classmethod
    def concat(cls, parts: list[SeamPairs], faces: list[int], points: list[int]) -> SeamPairs:
        """The seam pairs of several meshes on one atlas, their face and vertex ids offset by the
        ``faces`` and ``points`` counts of the meshes before."""
        f_off, p_off = np.cumsum([0, *faces[:-1]]), np.cumsum([0, *points[:-1]])
        return cls(
            **{k: np.concatenate([getattr(p, k) for p in parts]) for k in ("a0", "b0", "a1", "b1", "mirrored")},
            f0=np.concatenate([p.f0 + o for p, o in zip(parts, f_off, strict=True)]),
            f1=np.concatenate([p.f1 + o for p, o in zip(parts, f_off, strict=True)]),
            vertices=np.concatenate([p.vertices + o for p, o in zip(parts, p_off, strict=True)]),
        )  # fmt: skip

    def matrices(self, forward: bool = True) -> np.ndarray:
        """(E, 3, 3) T(s -> s') (``forward``) or T(s' -> s), acting on homogeneous column vectors (u, v, 1)."""
        src_a, src_b, dst_a, dst_b = (
            (self.a0, self.b0, self.a1, self.b1)
            if forward
            else (self.a1, self.b1, self.a0, self.b0)
        )
        d0, d1 = src_b - src_a, dst_b - dst_a
        l0, l1 = np.linalg.norm(d0, axis=1), np.linalg.norm(d1, axis=1)
        t0, t1 = np.arctan2(d0[:, 1], d0[:, 0]), np.arctan2(d1[:, 1], d1[:, 0])

        def rot(t):
            c, s = np.cos(t), np.sin(t)
            return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)

        scale = np.zeros((len(l0), 2, 2))
        scale[:, 0, 0] = np.divide(l1, l0, out=np.ones_like(l0), where=l0 > 0)  # longitudinal
        scale[:, 1, 1] = np.where(
            self.mirrored, -1.0, 1.0
        )  # a mirrored twin also reflects across the edge
        lin = rot(t1) @ scale @ rot(-t0)  # R(s -> s') S(s -> s') in the edge's frame
        m = np.zeros((len(l0), 3, 3))
        m[:, :2, :2] = lin
        m[:, :2, 2] = dst_a - np.einsum("eij,ej->ei", lin, src_a)
        m[:, 2, 2] = 1.0
        return m

    def travel(self, uv: np.ndarray, direction: np.ndarray | None = None, side: int = 0):
        """Maps points (and directions) near seam instances of ``side`` onto the twin instances.

        Each point uses its nearest seam instance on that side; returns (uv', direction', edge index).
        """
        uv = np.asarray(uv, float)
        a, b = (self.a0, self.b0) if side == 0 else (self.a1, self.b1)
        ab = b - a
        t = np.clip(
            np.einsum("ned,ed->ne", uv[:, None, :] - a[None], ab)
            / np.maximum((ab * ab).sum(1), 1e-300)[None],
            0,
            1,
        )
        closest = a[None] + t[..., None] * ab[None]
        e = np.argmin(((uv[:, None, :] - closest) ** 2).sum(-1), axis=1)
        m = self.matrices(forward=side == 0)[e]
        out = np.einsum("nij,nj->ni", m[:, :2, :2], uv) + m[:, :2, 2]
        d = (
            None
            if direction is None
            else np.einsum("nij,nj->ni", m[:, :2, :2], np.asarray(direction, float))
        )
        return out, d, e


def seam_pairs(mesh: Mesh, uv_set: str = "st") -> SeamPairs:
    """Every seam edge of ``mesh`` (two faces disagreeing in UV) with its two UV instances."""
    uv = mesh.uv_sets[uv_set]
    h0, h1, same = seam_half_edges(mesh, uv)  # same: side 1 runs as side 0 does
    idx = np.asarray(uv.indices, dtype=np.int64).reshape(-1)
    tri = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1)
    nxt = lambda h: h - h % 3 + (h % 3 + 1) % 3  # noqa: E731 - the corner a half-edge ends at
    va, vb = tri[h0], tri[nxt(h0)]
    a0, b0 = uv.values[idx[h0]], uv.values[idx[nxt(h0)]]
    # side 1 oriented so that a1 is the same 3D vertex as a0
    a1 = uv.values[idx[np.where(same, h1, nxt(h1))]]
    b1 = uv.values[idx[np.where(same, nxt(h1), h1)]]
    f0, f1 = h0 // 3, h1 // 3

    def orient(f):
        corners = uv.values[idx.reshape(-1, 3)[f]]
        d1, d2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
        return np.sign(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])

    return SeamPairs(
        a0=a0.reshape(-1, 2),
        b0=b0.reshape(-1, 2),
        a1=a1.reshape(-1, 2),
        b1=b1.reshape(-1, 2),
        f0=f0,
        f1=f1,
        vertices=np.stack([va, vb], 1),
        mirrored=orient(f0) != orient(f1),
    )


def snap(points: np.ndarray, tol: float) -> np.ndarray:
    """(N,) int64: one id per cluster of points joined by distances up to ``tol`` (the same id for
    the same place, whatever rounding the points went through), numbered by their first point."""
    from scipy.spatial import cKDTree  # deferred: only for atlases with shared texels

    pts = np.asarray(points, np.float64).reshape(-1, 2)
    close = cKDTree(pts).query_pairs(tol, output_type="ndarray").astype(np.int64)
    _, ids = _native.components(len(pts), close[:, 0], close[:, 1])
    return np.asarray(ids, np.int64)


def _instance_keys(pairs: SeamPairs, labels: np.ndarray, tol: float):
    """Per side, each pair's instance as an integer key row (chart, then its endpoints' ``snap``
    ids, the lower first) and whether that order is b before a."""
    n = len(pairs)
    ids = snap(np.concatenate([pairs.a0, pairs.b0, pairs.a1, pairs.b1]), tol).reshape(4, n)
    out = []
    for f, ia, ib in ((pairs.f0, ids[0], ids[1]), (pairs.f1, ids[2], ids[3])):
        flip = ia > ib
        out.append(
            (
                np.column_stack(
                    [labels[f].astype(np.int64), np.minimum(ia, ib), np.maximum(ia, ib)]
                ),
                flip,
            )
        )
    return out


def _lex_less(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a < b, lexicographically."""
    diff = a != b
    first = np.argmax(diff, axis=1)
    rows = np.arange(len(a))
    return diff.any(axis=1) & (a[rows, first] < b[rows, first])


def coincident(pairs: SeamPairs, labels: np.ndarray, tol: float):
    """Seam pairs that lie on one another in UV (both instances' ends within ``tol``, the same charts
    by ``labels`` per face, the same mirroring): the seams of mirrored or duplicated halves that share
    their texels (3.7). Returns (rep, aligned, clash): the first pair each one repeats (itself for the
    first of its kind); each pair's 3D vertices in the order that matches its repeats'; the charts of
    instances that lie on another pair's instance but lead to a different twin (their texels would
    have to sew two seams at once)."""
    n = len(pairs)
    if not n:
        return np.zeros(0, np.int64), np.zeros((0, 2), np.int64), set()
    (k0, f0), (k1, f1) = _instance_keys(pairs, labels, tol)
    low_is_1 = _lex_less(k1, k0)
    lo = np.where(low_is_1[:, None], k1, k0)
    hi = np.where(low_is_1[:, None], k0, k1)
    key = np.column_stack([lo, hi, pairs.mirrored.astype(np.int64)])
    _, first, which = np.unique(key, axis=0, return_index=True, return_inverse=True)
    which = which.reshape(-1)
    rep = first[which]
    flip = np.where(low_is_1, f1, f0)  # the lower instance's endpoints, in its sorted order
    v = pairs.vertices.astype(np.int64)
    aligned = np.where(flip[:, None], v[:, ::-1], v)
    # an instance that lies where another pair's does but belongs to a different pair key: a clash
    inst = np.concatenate([k0, k1])
    owner = np.concatenate([which, which])
    ik, iwhich = np.unique(inst, axis=0, return_inverse=True)
    iwhich = iwhich.reshape(-1)
    both = np.unique(np.column_stack([iwhich, owner]), axis=0)
    many = np.flatnonzero(np.bincount(both[:, 0], minlength=len(ik)) > 1)
    return rep, aligned, {int(c) for c in ik[many, 0]}


def distinct(pairs: SeamPairs, labels: np.ndarray, tol: float) -> SeamPairs:
    """The pairs less those lying on an earlier one (``coincident``), the 3D vertices of the repeats
    merged into the kept pairs' (the lowest id of the vertices they align with), so a chart border
    walked along kept pairs meets the same vertex ids whichever copy each seam came from."""
    rep, aligned, _ = coincident(pairs, labels, tol)
    dup = np.flatnonzero(rep != np.arange(len(pairs)))
    if not len(dup):
        return pairs
    # union-find over vertices, joined where a repeat aligns with its kept pair
    n_v = int(pairs.vertices.max()) + 1
    count, comp = _native.components(n_v, aligned[dup].reshape(-1), aligned[rep[dup]].reshape(-1))
    low = np.full(int(count), n_v, np.int64)
    np.minimum.at(low, comp, np.arange(n_v))
    keep = rep == np.arange(len(pairs))
    return SeamPairs(
        a0=pairs.a0[keep], b0=pairs.b0[keep], a1=pairs.a1[keep], b1=pairs.b1[keep],
        f0=pairs.f0[keep], f1=pairs.f1[keep], vertices=low[comp][pairs.vertices[keep]],
        mirrored=pairs.mirrored[keep],
    )  # fmt: skip
