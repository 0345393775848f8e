"""Seam-aware padding for engines that only filter bilinearly: gutter texels filled through the
Traveler's Map from the twin chart (not by dilation), then solved in least squares so that plain
bilinear lookups agree across every seam. Chart texels are never changed by default, so where charts
are packed with no gutter between them the bake cannot close the seam (the continuity map sampler
can); ``edit_charts`` also solves the chart texels the seams' bilinear footprints read, for the
least change from the artist's values that closes the seams (what seam erasure does)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.background import Background
from suture.pipeline.core.sampling import bilinear
from suture.pipeline.seams.system import (
    LAM,
    SeamSystem,
    normal_equations,
    sample_blocks,
    upper_csc,
    used_texels,
)
from suture.pipeline.seams.texels import dilate_into
from suture.pipeline.seams.travelers import TravelersMap


def bake(
    texture: np.ndarray,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    dilate_rest: int = 2,
    in_place: bool = False,
) -> np.ndarray:
    """A copy of ``texture`` (``in_place``: the float32 texture itself): every security-border texel
    takes the (bilinear) value of its center carried into the twin chart; other gutter texels are
    dilated; chart texels are untouched."""
    h, w = texture.shape[:2]
    same = in_place and texture.dtype == np.float32 and texture.flags.c_contiguous
    out = texture if same else np.array(texture, np.float32, copy=True)
    j, i = np.nonzero(travelers.seam >= 0)
    centers = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], 1)
    moved, _, _ = travelers.travel(centers)
    out[j, i] = bilinear(texture, moved, wrap)
    filled = travelers.inside | (travelers.seam >= 0)
    if dilate_rest:
        dilate_into(out, filled, dilate_rest)  # chart texels stay as they are
    return out


@dataclass(frozen=True)
class ChartEdits:
    """What ``bake_solved_edits`` did to chart texels (differences on 0..255, after the solve)."""

    texels: int  # chart texels the solve was allowed to change
    changed: int  # of them, how many changed by more than half an 8-bit step
    max: float  # the largest change of any channel
    rms: float  # RMS change over the changed texels' channels (0 when none changed)


def bake_solved(
    texture: np.ndarray,
    pairs,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    per_texel: int = 8,
    in_place: bool = False,
    reads: np.ndarray | None = None,
    system: SeamSystem | Background[SeamSystem] | None = None,
) -> np.ndarray:
    """A padded copy whose gutter texels are solved for, in least squares, so that plain bilinear
    filtering agrees across every seam (``per_texel`` points per texel of seam length, both UV
    instances); chart texels are never changed. Starts from (and is regularized toward) ``bake``;
    ``in_place``: a float32 ``texture`` becomes the result (no second full-size copy). ``reads``:
    the only texels (flat indices) the caller reads from the result, see ``bake_solved_edits``;
    ``system``: this layout's ``SeamSystem`` when the caller prepared it (at ``per_texel``)."""
    held, travelers = [travelers], None  # passed on, not kept: the solve frees it when it is done
    return bake_solved_edits(
        texture, pairs, held.pop(), wrap, per_texel, in_place, reads=reads, system=system
    )[0]


CHART_WEIGHT = 1e-2  # regularization of a chart texel toward the artist's value (gutter: LAM)
CLAMP_ROUNDS = 8  # solves at most, each holding the texels the last pushed out of 0..1 at 0 or 1


def bake_solved_edits(
    texture: np.ndarray,
    pairs,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    per_texel: int = 8,
    in_place: bool = False,
    edit_charts: bool = False,
    reads: np.ndarray | None = None,
    system: SeamSystem | Background[SeamSystem] | None = None,
) -> tuple[np.ndarray, ChartEdits]:
    """``bake_solved``; with ``edit_charts`` the chart texels that the seams' bilinear stencils read are
    unknowns too, regularized toward their own values (CHART_WEIGHT), so charts packed with no gutter
    still close their seams with the least change. Returns the image and what changed in charts.
    ``reads`` (flat texel indices): the caller reads only these texels of the result (``seams
    measure`` samples it on the seams), so the gutter beyond the security border is dilated only
    where the solve or they read it; when none of them is there, not at all (the dilation is a pass
    over the whole texture, and the values read are the same either way). ``system``: the
    layout's ``SeamSystem`` (chart texels held) when the caller prepared it, or a ``Background``
    preparing it while the start is baked."""
    h, w = texture.shape[:2]
    if not edit_charts:
        if system is None:  # built once the start is baked (its temporaries freed), on its texels
            system = functools.partial(SeamSystem, pairs, w, h, wrap, travelers.inside)
        held, travelers = [travelers], None  # handed on: freed once the start is baked
        baked = _bake_held(texture, held.pop(), wrap, in_place, reads, system, per_texel)
        return baked, ChartEdits(0, 0, 0.0, 0.0)
    import qdldl  # deferred with scipy.sparse (0.6 s of start-up)

    blocks = sample_blocks(pairs, w, h, per_texel)
    used, column = used_texels(pairs, w, h, wrap, per_texel, blocks)
    rest = 2  # rings of ordinary dilation beyond the security border
    if reads is not None and _all_filled(travelers, used, reads):
        rest = 0
    start = bake(texture, travelers, wrap, dilate_rest=rest, in_place=in_place)
    chart = travelers.inside.reshape(-1)[used]  # the texels charts cover
    travelers = None  # the border map is done with: freed here when the caller handed it over
    weight = np.where(chart, CHART_WEIGHT, LAM)
    free = np.arange(len(used))  # positions in ``used``: every one an unknown
    flat = start.reshape(-1, start.shape[2])
    in_chart = used[chart]
    before = flat[in_chart].copy()
    if not len(used):
        return start, ChartEdits(0, 0, 0.0, 0.0)
    values = flat[used].astype(np.float64)
    lo, hi = 0.0, 1.0
    # texels the solve pushes out of 0..1 are clamped and held there, then the rest solved again
    for _ in range(CLAMP_ROUNDS):
        reg = weight[free] ** 2
        lower, rhs = normal_equations(
            pairs, w, h, wrap, per_texel, blocks, column, free, values, lower=True
        )
        A = upper_csc(lower, reg)
        del lower
        rhs += reg[:, None] * values[free]
        ldl = qdldl.Solver(A, upper=True)  # as SeamSystem's, once for every channel
        del A
        out = np.stack([ldl.solve(np.ascontiguousarray(rhs[:, c])) for c in range(rhs.shape[1])], 1)
        del ldl, rhs
        off = ((out < lo - 1e-6) | (out > hi + 1e-6)).any(axis=1)
        values[free] = np.clip(out, lo, hi)
        free = free[~off]
        if not off.any() or not len(free):
            break
    np.clip(start, 0.0, 1.0, out=start)
    flat[used] = values.astype(np.float32)
    return start, _chart_edits(before, flat[in_chart])


def _bake_held(
    texture, travelers, wrap, in_place: bool, reads, system, per_texel: int = 8
) -> np.ndarray:
    """``bake_solved_edits`` with chart texels held: ``bake``'s start, the gutter texels the seams
    read solved by ``system``: a ``SeamSystem``, a ``Background`` preparing one (waited for once the
    start is baked, unless ``reads`` needs it first), or ``SeamSystem`` less its texture and
    ``per_texel``, called on the start (whose chart texels are the texture's)."""
    rest = 2  # rings of ordinary dilation beyond the security border
    if reads is not None:
        system = _ready(system, texture, per_texel)
        if _all_filled(travelers, system.used, reads):
            rest = 0
    start = bake(texture, travelers, wrap, dilate_rest=rest, in_place=in_place)
    travelers = None  # noqa: F841 - the border map is done with (freed when the caller handed it over)
    system = _ready(system, start, per_texel)
    used = system.used
    flat = start.reshape(-1, start.shape[2])
    if len(system.free):
        values = flat[used].astype(np.float64)
        # the gutter's few overshoots are just clipped
        values[system.free] = np.clip(system.solve(values), 0.0, 1.0)
        np.clip(start, 0.0, 1.0, out=start)
        flat[used] = values.astype(np.float32)
    return start


def _ready(system, texture: np.ndarray, per_texel: int) -> SeamSystem:
    if isinstance(system, Background):
        return system.result()
    return system if isinstance(system, SeamSystem) else system(texture, per_texel)


def _all_filled(travelers: TravelersMap, *texels: np.ndarray) -> bool:
    """Whether every one of these flat texel indices lies in a chart or in the security border:
    texels that ``bake``'s dilation of the rest of the gutter leaves as they are."""
    inside, seam = travelers.inside.reshape(-1), travelers.seam.reshape(-1)
    return all(bool((inside[t] | (seam[t] >= 0)).all()) for t in texels)


def _chart_edits(before: np.ndarray, after: np.ndarray) -> ChartEdits:
    if not len(before):
        return ChartEdits(0, 0, 0.0, 0.0)
    d = np.abs(after.astype(np.float64) - before) * 255.0
    changed = (d > 0.5).any(axis=1)
    rms = float(np.sqrt((d[changed] ** 2).mean())) if changed.any() else 0.0
    return ChartEdits(
        texels=len(before), changed=int(changed.sum()), max=round(float(d.max()), 4),
        rms=round(rms, 4),
    )  # fmt: skip
