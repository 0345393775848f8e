"""Cross-seam discontinuity (the metric seam erasure optimizes), for the ways a texture can be filtered.

For every seam pair, both UV instances are sampled at 4 points per texel of edge length (the same
parameter t on s and s'); the report gives the RMS and the maximum of the RGB difference on a 0-255
scale, the 95th percentile of the per-edge mean differences and the fraction of edges whose mean exceeds 1.
"""

from __future__ import annotations

import numpy as np
from suture import _native
from suture.pipeline.core.arrays import ranges
from suture.pipeline.render.scene import bilinear
from suture.pipeline.seams.pairs import SeamPairs


def coverage(uv_corners: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: texels whose centers lie in some UV triangle (row 0 at the top of the image)."""
    st = uv_corners.reshape(-1, 3, 2)
    xy = np.empty_like(st, dtype=np.float64)
    xy[..., 0] = st[..., 0] * width
    xy[..., 1] = (1.0 - st[..., 1]) * height
    tri, _ = _native.rasterize(np.ascontiguousarray(xy), width, height)
    return tri >= 0


def dilate(texture: np.ndarray, mask: np.ndarray, pixels: int = 2) -> np.ndarray:
    """Ordinary padding: each ring of empty texels takes the mean of its covered 8-neighbours."""
    tex = texture.astype(np.float64).copy()
    filled = mask.copy()
    for _ in range(pixels):
        acc = np.zeros_like(tex)
        count = np.zeros(mask.shape)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                # np.roll wraps at the image border, as repeat-wrapped texture filtering does
                count += np.roll(filled, (dy, dx), axis=(0, 1))
                acc += np.roll(tex * filled[..., None], (dy, dx), axis=(0, 1))
        new = ~filled & (count > 0)
        tex[new] = acc[new] / count[new][:, None]
        filled |= new
    return tex.astype(np.float32)


def sample_points(pairs: SeamPairs, width: int, height: int, per_texel: int = 4):
    """(points on s, points on s', edge of each point)."""
    scale = np.array([width, height], float)
    length = np.maximum(
        np.linalg.norm((pairs.b0 - pairs.a0) * scale, axis=1),
        np.linalg.norm((pairs.b1 - pairs.a1) * scale, axis=1),
    )
    n = np.maximum(1, np.ceil(per_texel * length)).astype(np.int64)
    edge = np.repeat(np.arange(len(pairs)), n)
    k = ranges(0, n)
    t = ((k + 0.5) / n[edge])[:, None]
    p0 = pairs.a0[edge] + t * (pairs.b0[edge] - pairs.a0[edge])
    p1 = pairs.a1[edge] + t * (pairs.b1[edge] - pairs.a1[edge])
    return p0, p1, edge


def discontinuity(sampler, pairs: SeamPairs, width: int, height: int) -> dict:
    """The report of one filtering method: ``sampler(uv) -> (N, >=3)`` values in 0..1."""
    p0, p1, edge = sample_points(pairs, width, height)
    d = np.abs(sampler(p0)[:, :3] - sampler(p1)[:, :3]) * 255.0
    per_edge = np.bincount(edge, weights=d.mean(axis=1), minlength=len(pairs)) / np.bincount(
        edge, minlength=len(pairs)
    )
    return {
        "rms": round(float(np.sqrt((d**2).mean())), 4),
        "max": round(float(d.max()), 4),
        "p95_edge_mean": round(float(np.percentile(per_edge, 95)), 4),
        "edges_above_1": round(float((per_edge > 1.0).mean()), 4),
        "samples": int(len(p0)),
    }


def measure_texture(
    texture: np.ndarray,
    uv_corners: np.ndarray,
    pairs: SeamPairs,
    wrap=("repeat", "repeat"),
    cmap=None,
) -> dict:
    """Plain bilinear, 2-pixel dilation padding and (given ``cmap``) the continuity map on one texture
    (0..1 values, row 0 at the top)."""
    h, w = texture.shape[:2]
    padded = dilate(texture, coverage(uv_corners, w, h), 2)
    report = {
        "plain_bilinear": discontinuity(lambda uv: bilinear(texture, uv, wrap), pairs, w, h),
        "dilation_2px": discontinuity(lambda uv: bilinear(padded, uv, wrap), pairs, w, h),
    }
    if cmap is not None:
        from suture.pipeline.seams.bake import bake_solved

        baked = bake_solved(texture, pairs, cmap.travelers(), wrap)
        report["baked"] = discontinuity(lambda uv: bilinear(baked, uv, wrap), pairs, w, h)
        report["continuity_map"] = discontinuity(
            lambda uv: cmap.sample(uv, texture, wrap), pairs, w, h
        )
    return report


def measure_asset(asset, uv_set: str = "st") -> dict:
    """``measure_texture`` for every mesh whose material has a base-colour texture read through ``uv_set``."""
    from suture.pipeline.core.images import read_texture
    from suture.pipeline.seams.pairs import seam_pairs

    meshes = []
    for m, ref in asset.base_color_meshes(uv_set):
        tex = asset.textures[ref.texture]
        img = read_texture(tex)
        pairs = seam_pairs(m, uv_set)
        if not len(pairs):
            continue
        from suture.pipeline.seams.sewing import ContinuityMap

        cmap = ContinuityMap(m, img.shape[1], img.shape[0], uv_set)
        report = measure_texture(
            img, m.uv_sets[uv_set].corners(), pairs, (ref.sampler.wrap_s, ref.sampler.wrap_t), cmap
        )
        meshes.append(
            {
                "mesh": m.path or m.name,
                "texture": tex.name,
                "size": [int(img.shape[1]), int(img.shape[0])],
                "seam_edges": len(pairs),
                **report,
            }
        )
    return {"uv_set": uv_set, "meshes": meshes}
