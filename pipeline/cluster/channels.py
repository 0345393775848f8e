"""Information channels (thesis 5.2.1): each gives, for the triangles of one cluster,
their weights p(x) and conditional distributions p(Y|x) as rows of a matrix.

Direct channels over triangles (orientation, stretch) have Y = the cluster's
triangles. Their p(y|x) depends on y only through one feature of y (its normal,
its stretch), so triangles are grouped into K bins of that feature and Y becomes
the bins, weighted by how many triangles each holds: exact when the triangles
of a bin share the feature, and otherwise close (see ci/bench/cluster_bench.py
for the measured error). Rows are K wide, never M wide: memory is O(M K).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.core.raytrace import cached, occluded


@dataclass
class ChannelData:
    """p(x) (``weights``, summing to 1) and p(Y|x) (``rows``, float32, each summing to 1)."""

    weights: np.ndarray
    rows: np.ndarray


class Channel:
    """A user-definable channel: subclass and implement ``init``."""

    name = "channel"

    def init(self, scene: Scene, tris: np.ndarray, frame: int) -> ChannelData:
        raise NotImplementedError

    def available(self, scene: Scene) -> str | None:
        """None when the channel applies to ``scene``, else why not."""
        return None


def _normalize_rows(r: np.ndarray) -> np.ndarray:
    s = r.sum(axis=1, keepdims=True)
    k = r.shape[1]
    out = np.divide(r, s, out=np.full_like(r, 1.0 / max(k, 1)), where=s > 0)
    return out.astype(np.float32)


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit directions (deterministic)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


class VisibilityChannel(Channel):
    """Indirect channel V -> T inverted to T -> V (5.2.1.1), sensitive to occlusion only.

    OR(t, v) is the fraction of ``samples`` points of t from which viewpoint v is
    unoccluded (Embree occlusion rays); viewpoints lie on a sphere of 3x the
    scene's bounding radius; p(v) = 1/N; p(t|v) = OR / sum_t OR; p(v|t) by Bayes.
    """

    name = "visibility"
    SAMPLES = np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])

    def __init__(self, viewpoints: int = 42, threads: int = 2) -> None:
        self.viewpoints = int(viewpoints)
        self.threads = threads

    def occlusion_ratio(self, scene: Scene, frame: int) -> np.ndarray:
        """(T, N) OR of every triangle from every viewpoint, cached per scene frame."""
        return cached(
            scene, ("occlusion", self.viewpoints, frame), lambda: self._occlusion(scene, frame)
        )

    def _occlusion(self, scene: Scene, frame: int) -> np.ndarray:
        pts = scene.frames[frame]
        lo, hi = pts.min(0), pts.max(0)
        center = (lo + hi) / 2
        radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)
        views = center + 3 * radius * fibonacci_sphere(self.viewpoints)
        tri = pts[scene.triangles]
        samples = np.einsum("sk,tkd->tsd", self.SAMPLES, tri).reshape(-1, 3)
        n = np.repeat(scene.normals(frame), len(self.SAMPLES), axis=0)
        visible = np.zeros((len(samples), len(views)), dtype=np.float32)
        eps = 1e-4 * radius
        for j, v in enumerate(views):
            d = v - samples
            dist = np.linalg.norm(d, axis=1)
            d /= dist[:, None]
            side = np.sign(np.einsum("ij,ij->i", n, d))[:, None]
            origin = samples + n * side * eps
            visible[:, j] = ~occluded(scene, frame, origin, d, dist - eps, threads=self.threads)
        return visible.reshape(len(tri), len(self.SAMPLES), -1).mean(axis=1)

    def init(self, scene: Scene, tris: np.ndarray, frame: int) -> ChannelData:
        orr = self.occlusion_ratio(scene, frame)[tris].astype(np.float64)
        n = orr.shape[1]
        col = orr.sum(axis=0, keepdims=True)
        p_t_given_v = np.divide(orr, col, out=np.zeros_like(orr), where=col > 0)
        p_t = p_t_given_v.sum(axis=1) / n  # p(v) = 1/N
        joint = p_t_given_v / n
        rows = _normalize_rows(
            joint
        )  # p(v|t) = p(v) p(t|v) / p(t); never-seen triangles get a uniform row
        w = p_t / p_t.sum() if p_t.sum() > 0 else np.full(len(tris), 1.0 / len(tris))
        return ChannelData(weights=np.maximum(w, 1e-12), rows=rows)


class OrientationChannel(Channel):
    """Direct channel T -> T (5.2.1.2): p(y|t) proportional to 1 - n(y) . n(t), binned by normal."""

    name = "orientation"

    def __init__(self, subdivisions: int = 2) -> None:
        import trimesh  # deferred: 1.2 s of start-up; render imports this package too

        self.directions = np.asarray(trimesh.creation.icosphere(subdivisions=subdivisions).vertices)

    def init(self, scene: Scene, tris: np.ndarray, frame: int) -> ChannelData:
        n = scene.normals(frame)[tris]
        # Bins: identical normals always share a bin; others go to the nearest direction.
        key = np.round(n, 6)
        uniq, exact = np.unique(key, axis=0, return_inverse=True)
        exact = exact.reshape(-1)
        if len(uniq) <= len(self.directions):
            bins = exact
        else:
            bins = np.argmax(n @ self.directions.T, axis=1)
            bins = np.unique(bins, return_inverse=True)[1].reshape(-1)
        k = int(bins.max()) + 1
        counts = np.bincount(bins, minlength=k).astype(np.float64)
        rep = np.zeros((k, 3))
        np.add.at(rep, bins, n)
        length = np.linalg.norm(rep, axis=1, keepdims=True)
        rep = np.divide(rep, length, out=np.zeros_like(rep), where=length > 0)
        rows = counts[None, :] * (1.0 - n @ rep.T)
        return ChannelData(
            weights=np.full(len(tris), 1.0 / len(tris)), rows=_normalize_rows(np.maximum(rows, 0.0))
        )


def degener_stretch(scene: Scene, frame: int = 0, theta: float = 1.0) -> np.ndarray:
    """Per-triangle stretch after Degener et al. (E_angle * E_area^theta), normalized to [0, 1].

    UVs are scaled per mesh so UV area equals 3D area; E is clipped at its 99th
    percentile before normalizing so one degenerate triangle does not flatten
    the rest; triangles without UVs get 0.
    """
    p = scene.frames[frame][scene.triangles]
    s = scene.uv
    out = np.zeros(scene.count)
    ok = ~np.isnan(s).any(axis=(1, 2))
    if not ok.any():
        return out
    q1, q2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a3 = 0.5 * np.linalg.norm(np.cross(q1, q2), axis=1)
    with np.errstate(invalid="ignore"):
        d1, d2 = s[:, 1] - s[:, 0], s[:, 2] - s[:, 0]
        a2 = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    e = np.zeros(scene.count)
    for mesh in np.unique(scene.mesh_of[ok]):
        sel = ok & (scene.mesh_of == mesh)
        scale = np.sqrt(a3[sel].sum() / max(np.abs(a2[sel]).sum() / 2, 1e-30))
        good = sel & (np.abs(a2) > 0) & (a3 > 0)
        A2 = a2[good] * scale * scale
        Ss = (q1[good] * (d2[good, 1:2] * scale) - q2[good] * (d1[good, 1:2] * scale)) / A2[:, None]
        St = (-q1[good] * (d2[good, 0:1] * scale) + q2[good] * (d1[good, 0:1] * scale)) / A2[
            :, None
        ]
        a = (Ss * Ss).sum(1)
        b = (Ss * St).sum(1)
        c = (St * St).sum(1)
        root = np.sqrt(np.maximum((a - c) ** 2 + 4 * b * b, 0))
        g1 = np.sqrt(np.maximum(0.5 * (a + c + root), 1e-30))
        g2 = np.sqrt(np.maximum(0.5 * (a + c - root), 1e-30))
        # Singular values of the 3D -> UV map are the inverses of the UV -> 3D ones.
        s1, s2 = 1 / g2, 1 / g1
        e_angle = s1 / s2 + s2 / s1
        e_area = s1 * s2 + 1 / (s1 * s2)
        e[good] = e_angle * e_area**theta - 4.0
        e[sel & ~good] = np.inf
    finite = e[ok & np.isfinite(e)]
    top = np.percentile(finite, 99) if len(finite) else 0.0
    if top <= 0:
        return out
    out[ok] = np.clip(e[ok] / top, 0.0, 1.0)
    return out


class StretchChannel(Channel):
    """Direct channel T -> T (5.2.1.3): p(y|t) proportional to 1 - |S(t) - S(y)|, binned by S."""

    name = "stretch"

    def __init__(self, bins: int = 64) -> None:
        self.bins = bins

    def available(self, scene: Scene) -> str | None:
        return None if scene.uv is not None and not np.isnan(scene.uv).all() else "no mesh has UVs"

    def init(self, scene: Scene, tris: np.ndarray, frame: int) -> ChannelData:
        s = cached(scene, ("stretch", frame), lambda: degener_stretch(scene, frame))[tris]
        q = np.minimum((s * self.bins).astype(np.int64), self.bins - 1)
        bins = np.unique(q, return_inverse=True)[1].reshape(-1)
        k = int(bins.max()) + 1
        counts = np.bincount(bins, minlength=k).astype(np.float64)
        rep = np.bincount(bins, weights=s, minlength=k) / counts
        rows = counts[None, :] * (1.0 - np.abs(s[:, None] - rep[None, :]))
        return ChannelData(weights=np.full(len(tris), 1.0 / len(tris)), rows=_normalize_rows(rows))


class MaterialChannel(Channel):
    """The example of a user-defined channel (5.2.1.4): one-hot over (material, UV chart).

    Triangles of different materials or UV charts are maximally different (JS = 1),
    so clusters never straddle a material boundary or a texture seam, where
    interpolating UVs in the renderer would be wrong.
    """

    name = "material"

    def init(self, scene: Scene, tris: np.ndarray, frame: int) -> ChannelData:
        ids = np.stack([scene.material[tris], scene.chart[tris]], axis=1)
        labels = np.unique(ids, axis=0, return_inverse=True)[1].reshape(-1)
        rows = np.zeros((len(tris), int(labels.max()) + 1), dtype=np.float32)
        rows[np.arange(len(tris)), labels] = 1.0
        return ChannelData(weights=np.full(len(tris), 1.0 / len(tris)), rows=rows)


CHANNELS = {
    "visibility": VisibilityChannel,
    "orientation": OrientationChannel,
    "stretch": StretchChannel,
    "material": MaterialChannel,
}
