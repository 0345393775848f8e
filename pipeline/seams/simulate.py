"""Gray-Scott reaction-diffusion in texture space (thesis 3.6, Fig. 36): the Laplacian's stencil reads
across seams through the Traveler's Map, so the pattern continues from chart to chart.

Every chart texel is simulated. Before each step the security-border texels around the charts take the
values at their centres carried into the twin chart (a bilinear stencil fixed once); with
``through="plain"`` they copy their chart neighbour instead (no flux across the chart's edge), which
is what a simulation on an ordinarily padded atlas does: the pattern breaks at every seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.sampling import bilinear, bilinear_stencils
from suture.pipeline.seams.texels import sample_points
from suture.pipeline.seams.travelers import TravelersMap


@dataclass
class GrayScott:
    """The model's parameters (texel units; the defaults grow labyrinth-like stripes)."""

    du: float = 0.16
    dv: float = 0.08
    feed: float = 0.035
    kill: float = 0.060
    dt: float = 1.0


def _border_stencils(travelers: TravelersMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(border texel flat ids, (n, 4) source texels, (n, 4) weights) through the Traveler's Map."""
    h, w = travelers.seam.shape
    j, i = np.nonzero(travelers.seam >= 0)
    centre = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], 1)
    moved, _, _ = travelers.travel(centre)
    idx, wts = bilinear_stencils(moved, w, h, ("repeat", "repeat"))
    # only chart texels are sources: drop (and renormalize away) gutter texels in the stencil
    inside = travelers.inside.reshape(-1)[idx]
    wts = np.where(inside, wts, 0.0)
    total = wts.sum(1, keepdims=True)
    ok = total[:, 0] > 1e-12
    wts = np.divide(wts, total, out=np.zeros_like(wts), where=total > 1e-12)
    return (j * w + i)[ok], idx[ok], wts[ok]


def _nearest_inside(inside: np.ndarray) -> np.ndarray:
    """For every texel, a 4-neighbour inside a chart to copy (itself when inside), or -1."""
    h, w = inside.shape
    flat = np.arange(h * w).reshape(h, w)
    out = np.where(inside, flat, -1)
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = np.roll(flat, (-dy, -dx), axis=(0, 1))
        take = (out < 0) & np.roll(inside, (-dy, -dx), axis=(0, 1))
        out[take] = nb[take]
    return out.reshape(-1)


def simulate(
    travelers: TravelersMap,
    steps: int = 3000,
    through: str = "map",
    seed: int = 0,
    model: GrayScott | None = None,
    progress=None,
) -> np.ndarray:
    """(H, W) concentration of V after ``steps`` steps (0 outside the charts); ``progress(i, n)`` is
    called every 100 steps."""
    model = model or GrayScott()
    h, w = travelers.seam.shape
    inside = travelers.inside
    rng = np.random.default_rng(seed)
    u = np.ones(h * w)
    v = np.zeros(h * w)
    # seeds: a few small squares of V in random chart texels
    cand = np.flatnonzero(inside.reshape(-1))
    if not len(cand):
        return v.reshape(h, w)
    for c in rng.choice(cand, size=min(len(cand), max(4, len(cand) // 2000)), replace=False):
        y, x = divmod(int(c), w)
        ys, xs = np.meshgrid(
            np.arange(y - 2, y + 3) % h, np.arange(x - 2, x + 3) % w, indexing="ij"
        )
        v[ys.ravel() * w + xs.ravel()] = 0.5
        u[ys.ravel() * w + xs.ravel()] = 0.5
    border, src, wts = _border_stencils(travelers) if through == "map" else (None, None, None)
    copy = _nearest_inside(inside)
    fill = np.flatnonzero(~inside.reshape(-1) & (copy >= 0))
    ins = inside.reshape(-1)
    for step in range(steps):
        if progress and step % 100 == 0:
            progress(step, steps)
        # boundary values: zero-flux copies, then (map) the twin chart's values on security borders
        u[fill], v[fill] = u[copy[fill]], v[copy[fill]]
        if border is not None and len(border):
            u[border] = (u[src] * wts).sum(1)
            v[border] = (v[src] * wts).sum(1)
        U, V = u.reshape(h, w), v.reshape(h, w)
        lu = np.roll(U, 1, 0) + np.roll(U, -1, 0) + np.roll(U, 1, 1) + np.roll(U, -1, 1) - 4 * U
        lv = np.roll(V, 1, 0) + np.roll(V, -1, 0) + np.roll(V, 1, 1) + np.roll(V, -1, 1) - 4 * V
        uvv = U * V * V
        nu = U + model.dt * (model.du * lu - uvv + model.feed * (1 - U))
        nv = V + model.dt * (model.dv * lv + uvv - (model.feed + model.kill) * V)
        u = np.where(ins, nu.reshape(-1), u)
        v = np.where(ins, nv.reshape(-1), v)
    return np.where(inside, v.reshape(h, w), 0.0)


def inward_seam_difference(
    field: np.ndarray, mesh, pairs, uv_set: str = "st", offset: float = 0.5
) -> float:
    """RMS difference of ``field`` (H, W) sampled ``offset`` texels inside each chart, on both sides of
    every seam (a pattern that continues across the seam gives close values there; a broken one
    does not)."""
    h, w = field.shape[:2]
    st = mesh.uv_sets[uv_set].corners().reshape(-1, 3, 2)
    p0, p1, edge = sample_points(pairs, w, h, 2)
    px = np.array([w, h], float)

    def inward(p, a, b, face):
        d = (b - a) * px
        n = np.stack([-d[:, 1], d[:, 0]], 1)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        centre = (st[face].mean(1) - a) * px
        n *= np.sign((centre * n).sum(1))[:, None]  # towards the seam face's interior
        return p + n * offset / px

    q0 = inward(p0, pairs.a0[edge], pairs.b0[edge], pairs.f0[edge])
    q1 = inward(p1, pairs.a1[edge], pairs.b1[edge], pairs.f1[edge])
    img = field[..., None] if field.ndim == 2 else field
    d = bilinear(img, q0)[:, 0] - bilinear(img, q1)[:, 0]
    return float(np.sqrt((d**2).mean()))
