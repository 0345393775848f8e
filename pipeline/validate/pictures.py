"""The HTML report's pictures, as PNG bytes: a thumbnail, the cluster preview, the cage influence map
and the seam heat map (cross-seam error drawn on the UV layout)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from suture.pipeline.core.images import write_image
from suture.pipeline.core.sampling import linear_to_srgb

THUMBNAIL = 160  # pixels
LAYOUT = 256  # pixels of the UV layout
SEAM_SCALE = 16.0  # 0-255 cross-seam difference drawn white


def png(pixels: np.ndarray, srgb: bool = True) -> bytes:
    """An (H, W, 3|4) 0..1 image (linear when ``srgb``: encoded on the way) as PNG bytes."""
    px = np.asarray(pixels, np.float32)[..., :3].copy()
    if srgb:
        px = linear_to_srgb(px)
    with tempfile.TemporaryDirectory(prefix="suture-validate-") as tmp:
        path = Path(tmp) / "p.png"
        write_image(path, np.clip(px, 0, 1))
        return path.read_bytes()


def seam_heat_map(mesh, pairs, per_edge: np.ndarray) -> np.ndarray:
    """The mesh's UV layout (covered texels grey) with each seam edge drawn from black through red
    to white by its mean cross-seam difference (SEAM_SCALE and above: white), both of its UV
    instances."""
    from suture.pipeline import render, seams  # deferred, as the pictures are: start-up

    n = LAYOUT
    img = np.full((n, n, 3), 0.06, np.float32)
    covered = seams.coverage(mesh.uv_sets["st"].corners(), n, n)
    img[covered] = 0.3
    colour = render.heat(per_edge / SEAM_SCALE)[:, :3]
    for a, b in ((pairs.a0, pairs.b0), (pairs.a1, pairs.b1)):
        steps = np.linspace(0.0, 1.0, 2 * n)[None, :, None]
        pts = a[:, None, :] + (b - a)[:, None, :] * steps  # (E, S, 2) st
        x = np.clip((pts[..., 0] * n).astype(int), 0, n - 1)
        y = np.clip(((1.0 - pts[..., 1]) * n).astype(int), 0, n - 1)
        img[y, x] = np.repeat(colour[:, None, :], pts.shape[1], axis=1)
    return img


def cluster_preview(asset) -> np.ndarray | None:
    """The clusters drawn (``cluster.render_clusters``) when every mesh carries cluster ids."""
    from suture.pipeline import cluster  # deferred: scipy.sparse's start-up, for a picture

    ids = []
    for m in asset.meshes:
        a = m.attributes.get("clusterId")
        if a is None:
            return None
        ids.append(a.corners().reshape(-1, 3)[:, 0].astype(np.int64))
    return cluster.render_clusters(cluster.Scene.from_asset(asset), np.concatenate(ids), 320, 240)
