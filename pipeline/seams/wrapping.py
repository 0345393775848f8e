"""Charts that leave the unit UV square and rely on texture wrapping: each is mapped, as a whole, into
the texture by its sampler's wrap mode (repeat: an integer shift; mirror: a shift by an even number
of periods, or a reflection about the period boundary for odd ones), so its texels and seams are
where the sampler reads them and the continuity map sews them there. A chart spanning more than one
period on a repeat or mirror axis cannot be mapped so and stays out of the map.

On a clamp-to-edge axis a chart outside the square stays where it lies: the sampler reads the edge
texels repeated there, so the map is built on the texture grown by ``Padding`` texels on those sides
(the grown texels copies of the edge ones, as the sampler reads them), where its seams are sewn as they
lie.

Sampled points go through ``into_unit``: a coordinate outside 0..1 on a repeat or mirror axis is
wrapped as the sampler wraps it. Where a repeat-wrapped chart's edge lies exactly on a period
boundary the two copies of that line are ambiguous (the unit square's copy is read)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from suture.pipeline.core.model import Indexed, Mesh

EPS = 1e-6  # UV units: a chart this close to the square is inside it
MARGIN = 4  # texels of the grown texture beyond the farthest clamped chart (its border and band)
MAX_SIDE = 16384  # texels: the grown texture's largest side


@dataclass(frozen=True)
class Wrapped:
    """How the charts outside the unit square were placed: ``moved`` {chart: (period u, period v,
    reflected u, reflected v)}; ``outside`` {chart: (uv min, uv max)} of those that cannot be mapped
    (left out); ``clamped`` {chart: (uv min, uv max)} of those outside on a clamp-to-edge axis, sewn
    where they lie there (mapped on a repeat or mirror axis as the others)."""

    moved: dict
    outside: dict
    clamped: dict = field(default_factory=dict)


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
    # a clamp axis keeps the chart where it lies; a repeat or mirror axis needs it within one period
    ok = out_of & (inside_axis | ~modes | fits).all(axis=1)
    period = np.where(inside_axis | ~modes, 0.0, period)
    mirror = np.array([wrap[0] == "mirror", wrap[1] == "mirror"])
    reflect = mirror & (np.abs(period) % 2 == 1)
    new = pts.copy()
    at = ok[corner_chart]
    k, r = period[corner_chart[at]], reflect[corner_chart[at]]
    new[at] = np.where(r, k + 1.0 - pts[at], pts[at] - k)
    shifted = ok & ((period != 0) | reflect).any(axis=1)
    clamped = ok & (~inside_axis & ~modes).any(axis=1)
    moved = {
        int(c): (int(period[c, 0]), int(period[c, 1]), bool(reflect[c, 0]), bool(reflect[c, 1]))
        for c in np.flatnonzero(shifted)
    }
    outside = {int(c): (lo[c], hi[c]) for c in np.flatnonzero(out_of & ~ok)}
    lo2 = np.full((n_charts, 2), np.inf)
    hi2 = np.full((n_charts, 2), -np.inf)
    np.minimum.at(lo2, corner_chart, new)
    np.maximum.at(hi2, corner_chart, new)
    held = {int(c): (lo2[c], hi2[c]) for c in np.flatnonzero(clamped)}
    return new.reshape(uv_corners.shape), Wrapped(moved, outside, held)


@dataclass(frozen=True)
class Padding:
    """The texture grown by ``left``, ``top``, ``right``, ``bottom`` texels (copies of the edge texels,
    as a clamp-to-edge sampler reads them there) for charts that lie beyond a clamped edge."""

    left: int = 0
    top: int = 0
    right: int = 0
    bottom: int = 0

    def __bool__(self) -> bool:
        return bool(self.left or self.top or self.right or self.bottom)

    def size(self, width: int, height: int) -> tuple[int, int]:
        """The grown texture's (width, height)."""
        return width + self.left + self.right, height + self.top + self.bottom

    def to_grown(self, uv: np.ndarray, width: int, height: int) -> np.ndarray:
        """Points of the texture (st) as points of the grown one: the same texel positions."""
        gw, gh = self.size(width, height)
        uv = np.asarray(uv, np.float64)
        out = np.empty_like(uv)
        out[..., 0] = (uv[..., 0] * width + self.left) / gw
        out[..., 1] = 1.0 - ((1.0 - uv[..., 1]) * height + self.top) / gh
        return out

    def from_grown(self, uv: np.ndarray, width: int, height: int) -> np.ndarray:
        """The inverse of ``to_grown``."""
        gw, gh = self.size(width, height)
        uv = np.asarray(uv, np.float64)
        out = np.empty_like(uv)
        out[..., 0] = (uv[..., 0] * gw - self.left) / width
        out[..., 1] = 1.0 - ((1.0 - uv[..., 1]) * gh - self.top) / height
        return out

    def grow(self, texture: np.ndarray) -> np.ndarray:
        """The grown texture: the edge texels repeated outwards."""
        if not self:
            return texture
        pad = [(self.top, self.bottom), (self.left, self.right)] + [(0, 0)] * (texture.ndim - 2)
        return np.pad(texture, pad, mode="edge")


def padding(held: dict, width: int, height: int) -> Padding:
    """The ``Padding`` that holds the clamped charts ``held`` ({chart: (uv min, uv max)},
    ``Wrapped.clamped``) with MARGIN texels to spare; none when they need none."""
    if not held:
        return Padding()
    lo = np.min([v[0] for v in held.values()], axis=0)
    hi = np.max([v[1] for v in held.values()], axis=0)

    def grow(beyond: float, n: int) -> int:
        return int(np.ceil(beyond * n)) + MARGIN if beyond > EPS else 0

    # st: v up, so v below 0 is below the image's bottom row
    return Padding(
        left=grow(-lo[0], width), top=grow(hi[1] - 1.0, height),
        right=grow(hi[0] - 1.0, width), bottom=grow(-lo[1], height),
    )  # fmt: skip


def placed_mesh(
    mesh: Mesh, uv_set: str, labels: np.ndarray, n_charts: int, wrap: tuple[str, str]
) -> tuple[Mesh, Wrapped]:
    """The mesh with ``uv_set`` replaced by ``place_charts``' corners (the same mesh when no chart
    moved)."""
    uv = mesh.uv_sets[uv_set]
    corners, how = place_charts(uv.corners(), labels, n_charts, wrap)
    if not how.moved:
        return mesh, how  # clamped charts stay where they lie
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


def grown_mesh(mesh: Mesh, uv_set: str, pad: Padding, width: int, height: int) -> Mesh:
    """The mesh with ``uv_set`` as points of the grown texture (``Padding.to_grown``)."""
    if not pad:
        return mesh
    uv = mesh.uv_sets[uv_set]
    values = pad.to_grown(uv.values, width, height)
    return dataclasses.replace(mesh, uv_sets={**mesh.uv_sets, uv_set: Indexed(values, uv.indices)})
