"""Cross-seam discontinuity (the metric seam erasure optimizes), for the ways a texture can be filtered.

For every seam pair, both UV instances are sampled at 4 points per texel of edge length (the same
parameter t on s and s'); the report gives the RMS and the maximum of the RGB difference on a 0-255
scale, the 95th percentile of the per-edge mean differences and the fraction of edges whose mean exceeds 1.
"""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.background import Background
from suture.pipeline.core.images import read_texture
from suture.pipeline.core.sampling import bilinear, bilinear_stencils
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.seams.bake import bake_solved
from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.sewing import ContinuityMap
from suture.pipeline.seams.system import SeamSystem
from suture.pipeline.seams.texels import coverage, dilate, dilate_into, sample_points
from suture.pipeline.seams.wrapping import padding, placed_mesh


def edge_differences(
    sampler, pairs: SeamPairs, width: int, height: int, points=None
) -> tuple[np.ndarray, np.ndarray]:
    """(the RGB difference of every sample pair, (N, 3) on 0..255; each seam edge's mean of them)
    for ``sampler(uv) -> (N, >=3)`` values in 0..1 (``points``: ``sample_points``' of the pairs, when
    the caller measures several samplers on them)."""
    p0, p1, edge = sample_points(pairs, width, height) if points is None else points
    d = np.abs(sampler(p0)[:, :3] - sampler(p1)[:, :3]) * 255.0
    per_edge = np.bincount(edge, weights=d.mean(axis=1), minlength=len(pairs)) / np.bincount(
        edge, minlength=len(pairs)
    )
    return d, per_edge


def discontinuity(sampler, pairs: SeamPairs, width: int, height: int, points=None) -> dict:
    """The report of one filtering method: ``sampler(uv) -> (N, >=3)`` values in 0..1."""
    return discontinuity_summary(*edge_differences(sampler, pairs, width, height, points))


def discontinuity_summary(d: np.ndarray, per_edge: np.ndarray) -> dict:
    """``discontinuity``'s report of ``edge_differences``."""
    return {
        "rms": round(float(np.sqrt((d**2).mean())), 4),
        "max": round(float(d.max()), 4),
        "p95_edge_mean": round(float(np.percentile(per_edge, 95)), 4),
        "edges_above_1": round(float((per_edge > 1.0).mean()), 4),
        "samples": int(len(d)),
    }


def measure_texture(
    texture: np.ndarray,
    uv_corners: np.ndarray,
    pairs: SeamPairs,
    wrap=("repeat", "repeat"),
    cmap=None,
    step=None,
    consume: bool = False,
) -> dict:
    """Plain bilinear, 2-pixel dilation padding and (given ``cmap``) the continuity map and the
    seam-aware bake on one texture (0..1 values, row 0 at the top); ``step(label)`` is called
    before each of them. ``consume``: a C-contiguous (H, W, C) float32 ``texture`` is dilated and
    baked in place (it holds the baked texture afterwards) instead of in full-size copies."""
    h, w = texture.shape[:2]
    say = step or (lambda label: None)
    points = sample_points(pairs, w, h)  # every filter is measured at the same points
    report, system = {}, None
    if cmap is not None:
        # the map is sampled first and let go (its tables are most of its memory): the bake's
        # system, which depends on the layout and the chart texels only, is then factorized on a
        # second core while the other filters are measured, without the tables alive beside it
        held = [cmap.travelers()]  # handed to the bake, which frees it once the border is filled
        say("continuity map")
        mapped = discontinuity(lambda uv: cmap.sample(uv, texture, wrap), pairs, w, h, points)
        cmap = None
        system = Background(SeamSystem, pairs, w, h, wrap, held[0].inside, texture)
    say("plain bilinear")
    report["plain_bilinear"] = discontinuity(
        lambda uv: bilinear(texture, uv, wrap), pairs, w, h, points
    )
    say("2-pixel dilation")
    own = (
        consume and texture.dtype == np.float32 and texture.ndim == 3 and texture.flags.c_contiguous
    )
    mask = coverage(uv_corners, w, h)
    if own and system is not None and not np.array_equal(mask, held[0].inside):
        system.result()  # it reads the chart texels: none may change under it
    # dilated in place, measured, and its rings put back (they are a fraction of the texels)
    if own:
        changed, before = dilate_into(texture, mask, 2, keep=True)
        padded = texture
    else:
        padded = dilate(texture, mask, 2)  # one padded copy alive at a time
    del mask
    report["dilation_2px"] = discontinuity(
        lambda uv: bilinear(padded, uv, wrap), pairs, w, h, points
    )
    padded = None  # noqa: F841 - frees it before the bake
    if own:  # chart texels, which the system reads, are not among them
        texture.reshape(h * w, -1)[changed] = before
        del changed, before
    if system is not None:
        say("seam-aware bake")
        # only its texels that the measure's samples read need their values
        reads = _read_texels(points, w, h, wrap)
        baked = bake_solved(
            texture, pairs, held.pop(), wrap, in_place=own, reads=reads, system=system
        )
        system = None
        report["baked"] = discontinuity(lambda uv: bilinear(baked, uv, wrap), pairs, w, h, points)
        report["continuity_map"] = mapped
    return report


def _read_texels(points, w: int, h: int, wrap) -> np.ndarray:
    """The flat indices (ascending) of the texels bilinear lookups at ``sample_points``' points read."""
    read = np.zeros(w * h, bool)
    for p in points[:2]:
        read[bilinear_stencils(p, w, h, wrap)[0]] = True
    return np.flatnonzero(read)


def read_texture_float(tex) -> np.ndarray:
    """``read_texture`` (float32, 0..1), an 8-bit file decoded as 8 bits and scaled here: the same
    values (the code times float32(1 / 255), as OpenImageIO converts), without the decoder's
    full-size float temporaries (1.8 GB at 8192²)."""
    img = read_texture(tex, keep_8bit=True)
    if img.dtype != np.uint8:
        return img
    return np.multiply(img, np.float32(1 / 255), dtype=np.float32)


MEASURE_STEPS = (
    "reading",
    "continuity map",
    "plain bilinear",
    "2-pixel dilation",
    "seam-aware bake",
)


def measure_meshes(
    asset, uv_set: str = "st", progress=None, stage=None, allow_external: bool = False
) -> list[dict]:
    """``measure_texture`` for every mesh whose material has a base-colour texture read through ``uv_set``
    (``progress(i, n, label)`` before each mesh's steps, ``MEASURE_STEPS``, and the parts of reading:
    seams, charts, continuity map, texture); the continuity map is the
    one ``stage`` (the asset's open stage) stores for the mesh at the texture's size, else built."""
    meshes = []
    todo = asset.base_color_meshes(uv_set)
    steps = len(MEASURE_STEPS)
    for i, (m, ref) in enumerate(todo):

        def step(label: str, i=i, name=m.name) -> None:
            if progress:
                progress(
                    i * steps + MEASURE_STEPS.index(label.split(":")[0]),
                    len(todo) * steps,
                    f"{name}: {label}",
                )

        tex = asset.textures[ref.texture]
        step("reading: seams")
        pairs = seam_pairs(m, uv_set)  # as the mesh has them: charts out of 0..1 read by wrapping
        if not len(pairs):
            # nothing to measure, but a texture that does not decode is an error
            read_texture(tex, keep_8bit=True)
            continue
        wrap = (ref.sampler.wrap_s, ref.sampler.wrap_t)
        step("reading: charts")
        n_charts, labels = chart_ids(m, m.uv_sets[uv_set])
        placed, how = placed_mesh(m, uv_set, labels, n_charts, wrap)  # where seams build sews them
        # the stored map is read before the texture: its sidecars' decoding is measure's largest
        # transient, and the texture need not be alive beside it
        step("reading: continuity map")
        cmap = (
            None
            if stage is None or not m.path
            else ContinuityMap.stored(stage, m.path, uv_set, placed, allow_external)
        )
        step("reading: texture")
        img = read_texture_float(tex)
        h, w = img.shape[:2]
        if cmap is None or (cmap.width, cmap.height) != (w, h):  # grown for charts beyond a clamp
            cmap = None
            cmap = ContinuityMap(placed, w, h, uv_set, padding=padding(how.clamped, w, h))
        # handed over, not kept here: measure_texture lets the map go before its bake
        held, cmap = [cmap], None
        # and the texture is dilated and baked in place: no full-size copy of it
        report = measure_texture(
            img, placed.uv_sets[uv_set].corners(), pairs, wrap, held.pop(), step, consume=True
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
    return meshes
