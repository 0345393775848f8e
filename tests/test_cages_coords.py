"""Cage coordinates (thesis 4.2, Eq. 8-9): MVC, GC (against numerical integration) and HC."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from suture import _native
from suture.pipeline.cages import gc_deform, green, harmonic, mean_value
from suture.pipeline.cages.coords import face_normals, green_gctriint


def cage(kind: str = "ico"):
    m = (
        trimesh.creation.icosphere(subdivisions=1)
        if kind == "ico"
        else trimesh.creation.box(extents=(2, 2, 2))
    )
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int32)


def inside(n: int, r: float = 0.55, seed: int = 0) -> np.ndarray:
    """Points in the ball of radius r (inside both test cages for r < 0.79, the icosphere's inradius)."""
    p = np.random.default_rng(seed).normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return p * r * np.random.default_rng(seed + 1).uniform(0, 1, (n, 1)) ** (1 / 3)


@pytest.mark.parametrize("kind", ["ico", "box"])
def test_mvc_partition_of_unity_and_linear_reproduction(kind):
    v, f = cage(kind)
    p = inside(500)
    w = mean_value(v, f, p)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
    np.testing.assert_allclose(w @ v, p, atol=1e-12)
    assert w.min() > 0  # convex cage: positive


def test_mvc_on_vertices_and_faces_interpolates():
    v, f = cage("box")
    w = mean_value(v, f, v[:3])
    np.testing.assert_allclose(w[:, :3], np.eye(3), atol=1e-12)
    tri = v[f[0]]
    center = tri.mean(0)
    w = mean_value(v, f, center[None])[0]
    np.testing.assert_allclose(w[f[0]], [1 / 3] * 3, atol=1e-9)  # on a face: its barycentrics
    assert abs(w.sum() - 1) < 1e-12 and np.abs(np.delete(w, f[0])).max() < 1e-9
    near = center + 1e-9 * (center / np.linalg.norm(center)) * -1  # just inside the face
    np.testing.assert_allclose(mean_value(v, f, near[None])[0] @ v, near, atol=1e-9)


def _quadrature_psi(eta: np.ndarray, tri: np.ndarray, k: int = 120) -> float:
    """psi_j(eta) = integral over face j of 1 / (4 pi |x - eta|), midpoint rule on k^2/2 sub-triangles' centers."""
    a, b, c = tri
    u, w = np.meshgrid((np.arange(k) + 0.5) / k, (np.arange(k) + 0.5) / k)
    m = u + w < 1
    pts = a + (b - a) * u[m][:, None] + (c - a) * w[m][:, None]
    area = np.linalg.norm(np.cross(b - a, c - a)) / 2
    return float((1 / (4 * np.pi * np.linalg.norm(pts - eta, axis=1))).mean() * area)


@pytest.mark.parametrize("green", [green, green_gctriint], ids=["closed", "gctriint"])
def test_gc_psi_matches_numerical_integration(green):
    v, f = cage("ico")
    p = inside(4, r=0.5, seed=3)
    _, psi = green(v, f, p)
    for i in range(len(p)):
        for j in (0, 5, 11, 17):
            assert psi[i, j] == pytest.approx(_quadrature_psi(p[i], v[f[j]]), rel=2e-3)


@pytest.mark.parametrize("green", [green, green_gctriint], ids=["closed", "gctriint"])
def test_gc_reproduces_points_and_similarities(green):
    v, f = cage("ico")
    p = inside(300, r=0.6)
    phi, psi = green(v, f, p)
    np.testing.assert_allclose(phi.sum(1), 1.0, atol=1e-9)
    np.testing.assert_allclose(phi @ v + psi @ face_normals(v, f), p, atol=1e-9)
    # Green coordinates are conformal: a rotation plus uniform scale of the cage moves points the same way.
    angle = 0.7
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    posed = 1.7 * v @ rot.T + [0.3, -0.2, 1.0]
    np.testing.assert_allclose(
        gc_deform(phi, psi, v, f, posed), 1.7 * p @ rot.T + [0.3, -0.2, 1.0], atol=1e-8
    )


@pytest.mark.parametrize("green", [green, green_gctriint], ids=["closed", "gctriint"])
def test_gc_where_the_projection_meets_an_edge_line(green):
    # At the box's centre every projection lands on a face diagonal; there the closed form is singular.
    v, f = cage("box")
    g = np.stack(np.meshgrid(*[np.linspace(-0.9, 0.9, 7)] * 3, indexing="ij"), -1).reshape(-1, 3)
    p = np.vstack([[0.0, 0.0, 0.0], [0.0, 0.3, -0.3], g])
    phi, psi = green(v, f, p)
    np.testing.assert_allclose(phi.sum(1), 1.0, atol=1e-9)
    np.testing.assert_allclose(phi @ v + psi @ face_normals(v, f), p, atol=1e-9)


@pytest.mark.parametrize("green", [green, green_gctriint], ids=["closed", "gctriint"])
def test_gc_small_angles_stay_finite(green):
    # A point very close to a face: the small-angle terms must not underflow to NaN or blow up.
    v, f = cage("box")
    c = v[f[0]].mean(0)
    p = c * (1 - 1e-7)
    phi, psi = green(v, f, p[None])
    assert np.isfinite(phi).all() and np.isfinite(psi).all()
    np.testing.assert_allclose(phi @ v + psi @ face_normals(v, f), p[None], atol=1e-6)


def test_gc_closed_form_equals_gctriint():
    # The fast closed form and the paper's GCTriInt algorithm agree everywhere inside, also close to
    # faces, edges and vertices.
    v, f = cage("ico")
    p = inside(500, r=0.9, seed=5)
    c = v[f].mean(1)
    near = np.vstack([c * (1 - 1e-4), v[f[:, :2]].mean(1) * (1 - 1e-3), v * (1 - 1e-3)])
    for pts in (p, near):
        phi, psi = green(v, f, pts)
        phi2, psi2 = green_gctriint(v, f, pts)
        np.testing.assert_allclose(phi, phi2, atol=1e-9)
        np.testing.assert_allclose(psi, psi2, atol=1e-9)


def test_hc_partition_of_unity_and_linear_precision():
    v, f = cage("ico")
    hc = harmonic(v, f, resolution=20)
    p = inside(400, r=0.45)
    w = hc.lookup(p)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
    assert w.min() >= -1e-12  # harmonic coordinates are non-negative
    # Shortley-Weller arms end on the surface: linear functions are reproduced to rounding.
    assert np.abs(w @ v - p).max() < 1e-12


def test_hc_linear_precision_up_to_the_surface():
    # In cut cells too (points up to 0.1% of the radius from the surface), and on a coarse grid.
    v, f = cage("ico")
    hc = harmonic(v, f, resolution=12)
    p = inside(2000, r=0.999, seed=7)
    p = p[trimesh.Trimesh(v, f).contains(p)]
    w = hc.lookup(p)
    assert len(p) > 1000
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
    assert np.abs(w @ v - p).max() < 1e-12


def test_native_coordinates_check_face_indices():
    v, f = cage("box")
    bad = f.copy()
    bad[0, 0] = 99
    with pytest.raises(_native.FormatError, match="cage face index out of range"):
        mean_value(v, bad, inside(2))
    with pytest.raises(_native.FormatError, match="cage face index out of range"):
        green(v, bad, inside(2))
