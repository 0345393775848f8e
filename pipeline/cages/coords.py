"""Cage coordinates of points inside one closed triangle cage.

* MVC, mean value coordinates (Ju, Schaefer, Warren 2005), native: robust on vertices and faces.
* GC, Green coordinates (Lipman, Levin, Cohen-Or 2008), native: vertex terms phi and face-normal
  terms psi, evaluated from closed-form edge integrals and the face's solid angle (3 logs and one
  atan2 per face). ``green_gctriint`` is the paper's algorithm (GCTriInt with the published erratum
  and a cot^2(theta/2) form for small angles), kept as the reference the fast form is tested against.
  Deformation scales each deformed face normal by the face's stretch factor.
* HC, harmonic coordinates (Joshi et al. 2007): Laplace solved on a grid inside the cage with
  scipy.sparse (one factorization, every cage vertex's right-hand side), trilinear lookup; defined
  inside the cage only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture import _native
from suture.pipeline.core.raytrace import build_embree, intersect_rays


def _cage(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(
        faces, dtype=np.int32
    )


def mean_value(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, threads: int = 2
) -> np.ndarray:
    """(N, V) mean value coordinates; rows sum to 1 and reproduce the points."""
    v, f = _cage(vertices, faces)
    return _native.mean_value(v, f, np.ascontiguousarray(points, dtype=np.float64), threads)


def green(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, threads: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """(phi (N, V), psi (N, F)) Green coordinates for an outward-oriented closed cage."""
    v, f = _cage(vertices, faces)
    return _native.green(v, f, np.ascontiguousarray(points, dtype=np.float64), threads)


def green_gctriint(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, threads: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Green coordinates by Lipman et al.'s GCTriInt (six calls per face): the reference for ``green``."""
    v, f = _cage(vertices, faces)
    return _native.green_gctriint(v, f, np.ascontiguousarray(points, dtype=np.float64), threads)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    t = vertices[faces]
    return _unit_normals(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])


def _unit_normals(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    # an explicit cross product: np.cross costs more than the arithmetic on a few faces
    n = np.empty_like(u)
    n[:, 0] = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    n[:, 1] = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    n[:, 2] = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    return n / np.maximum(np.sqrt((n * n).sum(1)), 1e-300)[:, None]


class ScaledNormals:
    """The face terms of Green-coordinate deformation, s_j n'_j: each posed face's unit normal times
    Lipman et al.'s stretch factor s_j = |(u', v')| / |(u, v)| over its edge vectors u, v. The rest
    terms are computed once, so deforming (or updating a few faces) pays for the posed ones only."""

    def __init__(self, rest: np.ndarray, faces: np.ndarray) -> None:
        self.faces = np.asarray(faces)
        t = rest[self.faces]
        u, w = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        c = np.cross(u, w)
        self.rest = np.stack(
            [(u * u).sum(1), (w * w).sum(1), (u * w).sum(1), np.sqrt((c * c).sum(1)) / 2], 1
        )

    def stretch(self, posed: np.ndarray, which: np.ndarray | slice = slice(None)) -> np.ndarray:
        return self._terms(posed, which)[1]

    def __call__(self, posed: np.ndarray, which: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(F, 3) s n' of the faces (or of the faces ``which``) under ``posed`` vertices."""
        n, s = self._terms(posed, which)
        return n * s[:, None]

    def _terms(self, posed, which):
        t = posed[self.faces[which]]
        u, w = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        uu, vv, uw, area = self.rest[which].T
        num = (u * u).sum(1) * vv - 2 * (u * w).sum(1) * uw + (w * w).sum(1) * uu
        return _unit_normals(u, w), np.sqrt(np.maximum(num, 0)) / (
            np.sqrt(8) * np.maximum(area, 1e-300)
        )


def stretch_factors(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Lipman et al.'s per-face scale s_j = |(u', v')| / |(u, v)| over the face's edge vectors u, v."""
    return ScaledNormals(rest, faces).stretch(posed)


def gc_deform(
    phi: np.ndarray, psi: np.ndarray, rest: np.ndarray, faces: np.ndarray, posed: np.ndarray
) -> np.ndarray:
    """Points deformed by Green coordinates: phi v' + psi (s n')."""
    return phi @ posed + psi @ ScaledNormals(rest, faces)(posed)


@dataclass
class HarmonicCoordinates:
    """Harmonic coordinates on a grid: ``lookup`` interpolates them trilinearly (inside the cage)."""

    origin: np.ndarray
    spacing: float
    values: np.ndarray  # (nx, ny, nz, V)
    inside: np.ndarray  # (nx, ny, nz) bool

    def lookup(self, points: np.ndarray) -> np.ndarray:
        g = (np.asarray(points, float) - self.origin) / self.spacing
        shape = np.array(self.inside.shape)
        i0 = np.clip(np.floor(g).astype(int), 0, shape - 2)
        f = np.clip(g - i0, 0.0, 1.0)
        out = np.zeros((len(g), self.values.shape[-1]))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = (
                        (f[:, 0] if dx else 1 - f[:, 0])
                        * (f[:, 1] if dy else 1 - f[:, 1])
                        * (f[:, 2] if dz else 1 - f[:, 2])
                    )
                    out += w[:, None] * self.values[i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz]
        s = out.sum(axis=1, keepdims=True)
        return np.divide(out, s, out=out, where=s > 0)


def _closest_barycentric(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentrics of the closest point on triangles (a, b, c) to points p (Ericson, Real-Time Collision Detection)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v_in, w_in = vb * denom, vc * denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    out = np.stack([1 - v_in - w_in, v_in, w_in], -1)
    cases = [
        ((d1 <= 0) & (d2 <= 0), lambda: np.stack([np.ones_like(d1), 0 * d1, 0 * d1], -1)),
        ((d3 >= 0) & (d4 <= d3), lambda: np.stack([0 * d1, np.ones_like(d1), 0 * d1], -1)),
        ((d6 >= 0) & (d5 <= d6), lambda: np.stack([0 * d1, 0 * d1, np.ones_like(d1)], -1)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), lambda: np.stack([1 - t_ab, t_ab, 0 * d1], -1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), lambda: np.stack([1 - t_ac, 0 * d1, t_ac], -1)),
        (
            (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
            lambda: np.stack([0 * d1, 1 - t_bc, t_bc], -1),
        ),
    ]
    done = np.zeros(d1.shape, bool)
    for mask, value in cases:
        m = mask & ~done
        if m.any():
            out[m] = value()[m]
        done |= m
    return out


def closest_on_surface(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, chunk: int = 2048
):
    """(face, barycentrics) of each point's closest point on a triangle mesh (brute force, for cages)."""
    t = vertices[faces]
    best_f = np.zeros(len(points), np.int64)
    best_b = np.zeros((len(points), 3))
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk, None, :]
        bary = _closest_barycentric(p, t[None, :, 0], t[None, :, 1], t[None, :, 2])
        q = np.einsum("pfk,fkd->pfd", bary, t)
        d = ((q - p) ** 2).sum(-1)
        k = np.argmin(d, axis=1)
        best_f[s : s + chunk] = k
        best_b[s : s + chunk] = bary[np.arange(len(k)), k]
    return best_f, best_b


def _axis_crossings(v, f, origins, axis, sign, spacing):
    """Where the segments origin -> origin + sign * spacing * e_axis cross the cage: (theta in (0, 1],
    triangle, barycentrics), exact in float64 (Embree finds the triangle); theta 1 and triangle -1 where
    no crossing is found within the segment."""
    d = np.zeros((len(origins), 3))
    d[:, axis] = sign
    hits = intersect_rays(build_embree(v[f]), origins, d)
    tri = hits["primID"].astype(np.int64)
    ok = (tri >= 0) & (hits["tfar"] <= spacing * (1 + 1e-3))
    tri = np.where(ok, tri, -1)
    t = v[f[np.maximum(tri, 0)]]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    den = n[:, axis] * sign
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = ((t[:, 0] - origins) * n).sum(1) / den
    ok &= np.isfinite(dist) & (dist > 0)
    theta = np.where(ok, np.clip(dist / spacing, 1e-9, 1.0), 1.0)
    q = origins + d * (theta * spacing)[:, None]
    areas = np.stack(
        [(np.cross(t[:, (k + 1) % 3] - q, t[:, (k + 2) % 3] - q) * n).sum(1) for k in range(3)],
        -1,
    )
    bary = np.clip(areas, 0, None)
    bary /= np.maximum(bary.sum(1, keepdims=True), 1e-300)
    return theta, np.where(ok, tri, -1), bary


def harmonic(vertices: np.ndarray, faces: np.ndarray, resolution: int = 24) -> HarmonicCoordinates:
    """Solves Laplace on the grid nodes inside the cage, one sparse LU for every cage vertex's
    right-hand side. Next to the surface the stencil is Shortley-Weller's: each arm that leaves the
    cage ends where it crosses the surface, at the cage's piecewise-linear hat functions there, so
    linear functions are reproduced exactly (linear precision to rounding). Outside nodes next to the
    surface get the values extrapolated linearly along their arms, for trilinear lookup in cut cells."""
    import scipy.sparse as sp  # deferred with the solver: HC alone needs scipy.sparse.linalg
    import scipy.sparse.linalg as spla
    import trimesh  # deferred too: 0.9 s of start-up, for HC's inside test alone

    v, f = _cage(vertices, faces)
    lo, hi = v.min(0), v.max(0)
    spacing = float((hi - lo).max()) / (resolution - 3)
    origin = lo - spacing
    shape = tuple(int(np.ceil((hi[i] - lo[i]) / spacing)) + 3 for i in range(3))
    grid = np.stack(
        np.meshgrid(*[origin[i] + spacing * np.arange(shape[i]) for i in range(3)], indexing="ij"),
        -1,
    ).reshape(-1, 3)
    inside = trimesh.Trimesh(v, f, process=False).contains(grid).reshape(shape)
    nv = len(v)
    idx_in = np.flatnonzero(inside.reshape(-1))
    n_in = len(idx_in)
    index = -np.ones(shape, np.int64)
    index.reshape(-1)[idx_in] = np.arange(n_in)
    coords = np.array(np.unravel_index(idx_in, shape)).T
    # arms[(ax, d)] = (neighbour inner index or -1, theta, hat values where the arm is cut)
    theta = np.ones((n_in, 3, 2))
    neighbour = np.full((n_in, 3, 2), -1, np.int64)
    cut: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    for ax in range(3):
        for k, d in enumerate((-1, 1)):
            nb = coords.copy()
            nb[:, ax] += d
            inner = index[nb[:, 0], nb[:, 1], nb[:, 2]]
            neighbour[:, ax, k] = inner
            out = np.flatnonzero(inner < 0)
            th, tri, bary = _axis_crossings(v, f, grid[idx_in[out]], ax, d, spacing)
            hat = np.zeros((len(out), nv))
            found = tri >= 0
            np.add.at(
                hat,
                (np.repeat(np.flatnonzero(found), 3), f[tri[found]].reshape(-1)),
                bary[found].reshape(-1),
            )
            if (
                ~found
            ).any():  # the classification and the rays disagree: the closest surface point
                miss = np.flatnonzero(~found)
                mt, mb = closest_on_surface(
                    v, f, grid[np.ravel_multi_index(nb[out[miss]].T, shape)]
                )
                np.add.at(hat, (np.repeat(miss, 3), f[mt].reshape(-1)), mb.reshape(-1))
            theta[out, ax, k] = th
            cut[(ax, k)] = (out, hat)
    rows, cols, data = [], [], []
    rhs = np.zeros((n_in, nv))
    diag = np.zeros(n_in)
    for ax in range(3):
        tm, tp = theta[:, ax, 0], theta[:, ax, 1]
        for k, t in enumerate((tm, tp)):
            c = 2.0 / ((tm + tp) * t)
            diag += c
            inner = neighbour[:, ax, k]
            m = inner >= 0
            rows.append(np.flatnonzero(m))
            cols.append(inner[m])
            data.append(-c[m])
            out, hat = cut[(ax, k)]
            rhs[out] += c[out, None] * hat
    rows.append(np.arange(n_in))
    cols.append(np.arange(n_in))
    data.append(diag)
    A = sp.csc_matrix(
        (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(n_in, n_in)
    )
    # Rows are diagonally dominant (an M-matrix) and the pattern is symmetric: no pivoting needed.
    lu = spla.splu(
        A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    sol = lu.solve(rhs)
    values = np.zeros(shape + (nv,))
    flat = values.reshape(-1, nv)
    flat[idx_in] = sol
    # Outside nodes next to the surface: u_in + (u_surface - u_in) / theta along each cut arm, averaged.
    acc = np.zeros((int(np.prod(shape)), nv))
    count = np.zeros(int(np.prod(shape)))
    for (ax, k), (out, hat) in cut.items():
        nb = coords[out].copy()
        nb[:, ax] += (-1, 1)[k]
        target = np.ravel_multi_index(nb.T, shape)
        ext = sol[out] + (hat - sol[out]) / theta[out, ax, k][:, None]
        np.add.at(acc, target, ext)
        np.add.at(count, target, 1.0)
    near = count > 0
    flat[near] = acc[near] / count[near, None]
    # Corners of cut cells that touch the cage only diagonally: extrapolated from two valued nodes in
    # line (2 u1 - u2, exact for linear functions), until every corner of a cell meeting the inside has one.
    from scipy.ndimage import binary_dilation  # deferred: HC alone needs it

    valued = (inside.reshape(-1) | near).reshape(shape)
    band = binary_dilation(inside, structure=np.ones((3, 3, 3), bool)) & ~valued
    for _ in range(3):
        if not band.any():
            break
        acc = np.zeros(shape + (nv,))
        count = np.zeros(shape)
        for ax in range(3):
            for d in (-1, 1):
                u1 = np.roll(values, -d, axis=ax)
                u2 = np.roll(values, -2 * d, axis=ax)
                ok = band & np.roll(valued, -d, axis=ax) & np.roll(valued, -2 * d, axis=ax)
                acc[ok] += 2 * u1[ok] - u2[ok]
                count[ok] += 1
        got = count > 0
        values[got] = acc[got] / count[got][:, None]
        valued |= got
        band &= ~got
    return HarmonicCoordinates(origin=origin, spacing=spacing, values=values, inside=valued)
