"""A picture of the clusters: Embree primary rays, one colour per cluster id, shaded by facing."""

from __future__ import annotations

import numpy as np
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.core.raytrace import first_hit


def palette(ids: np.ndarray) -> np.ndarray:
    """Distinct, stable colours per id (golden-ratio hues)."""
    h = (np.asarray(ids, dtype=np.float64) * 0.618033988749895) % 1.0
    s, v = 0.65, 0.95
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = np.full_like(h, v * (1 - s)), v * (1 - s * f), v * (1 - s * (1 - f))
    out = np.empty((len(h), 3))
    for k in range(6):
        sel = i == k
        out[sel] = _hsv_row(k, v, p[sel], q[sel], t[sel])
    return out


def _hsv_row(k: int, v: float, p: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    vv = np.full_like(p, v)
    rows = [(vv, t, p), (q, vv, p), (p, vv, t), (p, q, vv), (t, p, vv), (vv, p, q)]
    return np.stack(rows[k], axis=1)


def iso_camera(points: np.ndarray, width: int, height: int, fov: float = 35.0):
    """An iso-view camera framing ``points``: (eye, forward, right, up, tan(fov/2))."""
    lo, hi = points.min(0), points.max(0)
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)
    forward = -np.array([1.0, 0.8, 1.2]) / np.linalg.norm([1.0, 0.8, 1.2])
    tan = np.tan(np.radians(fov) / 2)
    eye = center - forward * radius / np.sin(np.radians(fov) / 2) * 1.05
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return eye, forward, right, up, tan


def render_clusters(
    scene: Scene, ids: np.ndarray, width: int = 640, height: int = 480
) -> np.ndarray:
    """(H, W, 3) float image of the clusters on a dark background."""
    eye, fwd, right, up, tan = iso_camera(scene.frames[0], width, height)
    aspect = width / height
    j, i = np.mgrid[0:height, 0:width]
    x = ((i + 0.5) / width * 2 - 1) * tan * aspect
    y = (1 - (j + 0.5) / height * 2) * tan
    d = fwd[None, :] + x.reshape(-1, 1) * right + y.reshape(-1, 1) * up
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape)
    prim, _ = first_hit(scene, 0, o, d)
    img = np.full((height * width, 3), 0.08)
    hit = prim >= 0
    n = scene.normals(0)[prim[hit]]
    shade = 0.35 + 0.65 * np.abs(np.einsum("ij,ij->i", n, d[hit]))
    img[hit] = palette(ids[prim[hit]]) * shade[:, None]
    return img.reshape(height, width, 3)
