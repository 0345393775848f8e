"""Charts that leave the unit UV square and rely on texture wrapping: each is mapped, as a whole, into
the texture by its sampler's wrap mode (repeat: an integer shift; mirror: a shift by an even number
of periods, or a reflection about the period boundary for odd ones), so its texels and seams are
where the sampler reads them and the continuity map sews them there. A chart spanning more than one
period, or outside the square on a clamp-to-edge axis, cannot be mapped so and stays out of the map.

Sampled points go through ``into_unit``: a coordinate outside 0..1 on a repeat or mirror axis is
wrapped as the sampler wraps it. Where a repeat-wrapped chart's edge lies exactly on a period
boundary the two copies of that line are ambiguous (the unit square's copy is read)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.model import Indexed, Mesh

EPS = 1e-6  # UV units: a chart this close to the square is inside it


@dataclass(frozen=True)
class Wrapped:
    """How the charts outside the unit square were placed: ``moved`` {chart: (period u, period v,
    reflected u, reflected v)}; ``outside`` {chart: (uv min, uv max)} of those left where they are."""

    moved: dict
    outside: dict


def place_charts(
    uv_corners: np.ndarray, labels: np.ndarray, n_charts: int, wrap: tuple[str, str]
) -> tuple[np.ndarray, Wrapped]:
    """(the corners with every chart that leaves the unit square mapped into it by ``wrap`` where it
    fits in one period, what was done). ``uv_corners``: (3 T, 2); ``labels``: chart per triangle."""
    t = uv_corners.reshape(-1, 3, 2)
    corner_chart = np.repeat(labels, 3)
    pts = t.reshape(-1, 2)
    lo = np.full((n_charts, 2), np.inf)
    hi = np.full((n_charts, 2), -np.inf)
    np.minimum.at(lo, corner_chart, pts)
    np.maximum.at(hi, corner_chart, pts)
    out_of = ((lo < -EPS) | (hi > 1 + EPS)).any(axis=1) & np.isfinite(lo).all(axis=1)
    if not out_of.any():
        return uv_corners, Wrapped({}, {})
    period = np.floor(lo + EPS)
    fits = hi - period <= 1 + EPS
    inside_axis = (lo >= -EPS) & (hi <= 1 + EPS)
    modes = np.array([wrap[0] in ("repeat", "mirror"), wrap[1] in ("repeat", "mirror")])
    ok = out_of & (inside_axis | (fits & modes)).all(axis=1)
    period = np.where(inside_axis, 0.0, period)
    mirror = np.array([wrap[0] == "mirror", wrap[1] == "mirror"])
    reflect = mirror & (np.abs(period) % 2 == 1)
    new = pts.copy()
    at = ok[corner_chart]
    k, r = period[corner_chart[at]], reflect[corner_chart[at]]
    new[at] = np.where(r, k + 1.0 - pts[at], pts[at] - k)
    moved = {
        int(c): (int(period[c, 0]), int(period[c, 1]), bool(reflect[c, 0]), bool(reflect[c, 1]))
        for c in np.flatnonzero(ok)
    }
    outside = {int(c): (lo[c], hi[c]) for c in np.flatnonzero(out_of & ~ok)}
    return new.reshape(uv_corners.shape), Wrapped(moved, outside)


def placed_mesh(
    mesh: Mesh, uv_set: str, labels: np.ndarray, n_charts: int, wrap: tuple[str, str]
) -> tuple[Mesh, Wrapped]:
    """The mesh with ``uv_set`` replaced by ``place_charts``' corners (the same mesh when no chart
    moved)."""
    uv = mesh.uv_sets[uv_set]
    corners, how = place_charts(uv.corners(), labels, n_charts, wrap)
    if not how.moved:
        return mesh, how
    return dataclasses.replace(
        mesh, uv_sets={**mesh.uv_sets, uv_set: Indexed.from_corners(corners)}
    ), how


def into_unit(uv: np.ndarray, wrap: tuple[str, str]) -> np.ndarray:
    """Sampled points with each coordinate outside 0..1 on a repeat or mirror axis wrapped as the
    sampler wraps it (the same array when none is)."""
    out = None
    for axis, mode in enumerate(wrap):
        if mode not in ("repeat", "mirror"):
            continue
        c = uv[:, axis]
        off = (c < 0.0) | (c > 1.0)
        if not off.any():
            continue
        if out is None:
            out = np.array(uv, float, copy=True)
        x = c[off]
        k = np.floor(x)
        f = x - k
        out[off, axis] = np.where((mode == "mirror") & (np.abs(k) % 2 == 1), 1.0 - f, f)
    return uv if out is None else out
