"""*Cages (thesis 4.2): reproduction, linear precision, C0/C1 across borders, locality."""

from __future__ import annotations

import numpy as np
import pytest
from suture.pipeline.cages.rig import Rig
from suture.pipeline.cages.shapes import box_cage
from suture.pipeline.core.errors import InputError, UsageError


def hexa(lo, hi):
    """Axis-aligned box cage (8 corners, 12 triangles) that neighbouring boxes triangulate alike."""
    return box_cage(lo, hi)


def grid_rig(nx: int, ny: int, nz: int, coords: str = "mvc", per_cage=None) -> Rig:
    meshes = []
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                v, f = hexa((i, j, k), (i + 1, j + 1, k + 1))
                meshes.append((f"c{i}{j}{k}", v, f))
    return Rig.from_meshes(meshes, coords, per_cage)


def points_in(lo, hi, n=300, seed=0):
    return np.random.default_rng(seed).uniform(lo, hi, (n, 3))


def posed_all(rig: Rig, fn) -> dict:
    return {c.name: fn(rig.vertices[c.points]) for c in rig.cages}


@pytest.mark.parametrize("coords", ["mvc", "gc"])
def test_rest_pose_and_affine_reproduction(coords):
    rig = grid_rig(2, 1, 1, coords)
    p = points_in((0.02, 0.02, 0.02), (1.98, 0.98, 0.98))
    bd = rig.bind(p)
    size = np.ptp(p, axis=0).max()
    assert np.abs(bd.deform({}) - p).max() <= 1e-9 * size
    m = np.array([[1.1, 0.2, 0.0], [0.0, 0.9, 0.1], [0.05, 0.0, 1.2]])
    off = np.array([0.3, -0.1, 0.2])
    moved = bd.deform(posed_all(rig, lambda v: v @ m.T + off))
    if coords == "gc":
        m, off = (
            1.3 * np.eye(3),
            off,
        )  # GC reproduce similarities (conformal), not general affine maps
        moved = bd.deform(posed_all(rig, lambda v: v @ m.T + off))
    assert np.abs(moved - (p @ m.T + off)).max() <= 1e-8 * size


def _one_sided(rig: Rig, posed: dict, base: np.ndarray, axis: int, h: float = 1e-4):
    step = np.zeros(3)
    step[axis] = h
    pts = np.vstack([base - step, base, base + step])
    d = rig.bind(pts).deform(posed)
    return d[1], (d[1] - d[0]) / h, (d[2] - d[1]) / h


def _pose(rig: Rig, name: str, select, offset) -> dict:
    c = rig.cages[rig.by_name[name]]
    v = rig.vertices[c.points].copy()
    v[select(v)] += offset
    return {name: v}


@pytest.mark.parametrize("left, right", [("mvc", "mvc"), ("mvc", "gc"), ("gc", "mvc")])
def test_c1_across_a_border(left, right):
    rig = grid_rig(2, 1, 1, per_cage={"c000": {"coords": left}, "c100": {"coords": right}})
    posed = _pose(rig, "c100", lambda v: v[:, 0] > 1.5, [0.3, 0.4, 0.1])
    for y, z in ((0.3, 0.4), (0.5, 0.5), (0.8, 0.2)):
        value, dl, dr = _one_sided(rig, posed, np.array([[1.0, y, z]]), axis=0)
        assert (
            np.abs(dl - dr).max() < 2e-3
        )  # one-sided derivatives agree (first-order differences, h = 1e-4)
    # The plain piecewise transformation (each cage's own MVC) has a derivative jump there.
    from suture.pipeline.cages import mean_value

    v = rig.vertices.copy()
    c1 = rig.cages[rig.by_name["c100"]]
    v[c1.points] = posed["c100"]
    h = 1e-4
    sides = []
    for name, xs in (("c000", (1.0 - h, 1.0)), ("c100", (1.0, 1.0 + h))):
        c = rig.cages[rig.by_name[name]]
        ids = c.vertices
        pts = np.array([[x, 0.3, 0.4] for x in xs])
        w = mean_value(rig.vertices[ids], np.searchsorted(ids, c.faces).astype(np.int32), pts)
        d = w @ v[ids]
        sides.append((d[1] - d[0]) / h)
    assert np.abs(sides[0] - sides[1]).max() > 0.05


def test_c1_where_four_cages_meet():
    rig = grid_rig(2, 2, 1)
    assert any(len(rig.join_cage(v)[0]) == 4 for v in range(len(rig.vertices)))
    posed = _pose(rig, "c110", lambda v: (v[:, 0] > 1.5) & (v[:, 1] > 1.5), [0.2, 0.3, 0.25])
    for axis in (0, 1):
        value, dl, dr = _one_sided(rig, posed, np.array([[1.0, 1.0, 0.5]]), axis=axis)
        assert np.abs(dl - dr).max() < 2e-3


def test_interior_boundary_vertex():
    rig = grid_rig(2, 2, 2)
    center = int(np.argmin(np.linalg.norm(rig.vertices - 1.0, axis=1)))
    cs, _, interior = rig.join_cage(center)
    assert interior and len(cs) == 8
    v = rig.vertices.copy()
    posed = {}
    for c in rig.cages:  # move the centre vertex in every cage that has it
        pts = v[c.points].copy()
        pts[c.points == center] += [0.15, -0.1, 0.2]
        posed[c.name] = pts
    bd = rig.bind(rig.vertices[center][None])
    np.testing.assert_allclose(
        bd.deform(posed)[0], rig.vertices[center] + [0.15, -0.1, 0.2], atol=1e-9
    )
    value, dl, dr = _one_sided(rig, posed, np.array([[1.0, 0.6, 0.7]]), axis=0)
    assert np.abs(dl - dr).max() < 2e-3


def test_locality_beyond_adjacent_cages():
    rig = grid_rig(3, 1, 1)  # c000 | c100 | c200
    p = points_in((0.02, 0.02, 0.02), (2.98, 0.98, 0.98), n=600)
    bd = rig.bind(p)
    far = lambda v: v[:, 0] > 2.5  # noqa: E731 - the x = 3 face of c200: on no border
    moved = bd.deform(_pose(rig, "c200", far, [0.5, 0.2, 0.0]))
    changed = np.linalg.norm(moved - p, axis=1) > 1e-12
    assert changed.any()
    assert not changed[p[:, 0] < 1.0].any()  # c000 is not adjacent to c200: untouched
    # In c100, only where b < 1 (its blend region towards c200) may points move.
    in_mid = (p[:, 0] > 1.0) & (p[:, 0] < 2.0)
    assert not (changed & in_mid & (bd.b >= 1.0)).any()


def test_bad_rigs_have_clear_errors():
    v, f = hexa((0, 0, 0), (1, 1, 1))
    with pytest.raises(InputError, match="cage open is open or non-manifold"):
        Rig.from_meshes([("open", v, f[:-1])])
    with pytest.raises(InputError, match=r"cage inward has inward faces"):
        Rig.from_meshes([("inward", v, f[:, ::-1])])
    v2, f2 = hexa((0.5, 0, 0), (1.5, 1, 1))
    with pytest.raises(InputError, match="leaf cages a and b overlap"):
        Rig.from_meshes([("a", v, f), ("b", v2, f2)])
    v3, f3 = hexa((1, 0, 0), (2, 1, 1))
    f3 = f3.copy()
    f3[0], f3[1] = (
        [f3[0][0], f3[0][1], f3[1][2]],
        [f3[0][1], f3[0][2], f3[1][2]],
    )  # the shared quad split the other way
    with pytest.raises(InputError, match="border faces of cages .* do not match exactly"):
        Rig.from_meshes([("a", v, f), ("b", v3, f3)])
    rig = Rig.from_meshes([("a", v, f)])
    with pytest.raises(InputError, match=r"2 points lie outside every cage \(first indices 1, 2\)"):
        rig.bind(np.array([[0.5, 0.5, 0.5], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.5]]))


def test_posed_points_follow_the_cage_files_order():
    # The second cage lists its points in an order unrelated to the rig's vertex ids.
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vb, fb = hexa((1, 0, 0), (2, 1, 1))
    perm = np.array([7, 2, 5, 0, 3, 6, 1, 4])
    inv = np.argsort(perm)
    rig = Rig.from_meshes([("A", va, fa), ("B", vb[perm], inv[fb])])
    p = points_in((1.05, 0.05, 0.05), (1.95, 0.95, 0.95), n=50)
    moved = rig.bind(p).deform({"A": va + [0.0, 0.0, 0.5], "B": vb[perm] + [0.0, 0.0, 0.5]})
    np.testing.assert_allclose(moved, p + [0.0, 0.0, 0.5], atol=1e-9)


def test_twelve_cage_grid_with_interior_vertices():
    rig = grid_rig(3, 2, 2)
    interior = [v for v in range(len(rig.vertices)) if rig.join_cage(v)[2]]
    assert len(interior) == 2  # (1, 1, 1) and (2, 1, 1)
    posed = {}
    for c in rig.cages:
        pts = rig.vertices[c.points].copy()
        pts[np.isin(c.points, interior)] += [0.1, 0.15, -0.1]
        posed[c.name] = pts
    for base in ([[1.5, 1.0, 0.7]], [[1.0, 0.6, 1.3]]):
        value, dl, dr = _one_sided(rig, posed, np.array(base), axis=1 if base[0][1] == 1.0 else 0)
        assert np.abs(dl - dr).max() < 2e-3


def test_multi_level_sequence_without_rebinding():
    """Fig. 63: leaf, internal, internal, leaf edits; mesh coordinates are bound once."""
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vb, fb = hexa((1, 0, 0), (2, 1, 1))
    vp, fp = hexa((-0.5, -0.5, -0.5), (2.5, 1.5, 1.5))  # internal: owns A's and B's points
    vq, fq = hexa((-1, -1, -1), (3, 2, 2))  # internal above P
    rig = Rig.from_meshes([("A", va, fa), ("B", vb, fb), ("P", vp, fp), ("Q", vq, fq)],
                          per_cage={"A": {"parent": "P"}, "B": {"parent": "P"}, "P": {"parent": "Q"}})  # fmt: skip
    assert [c.name for c in rig.cages] == ["A", "B"] and {
        c.name: c.level for c in rig.all_cages
    } == {"A": 0, "B": 0, "P": 1, "Q": 2}
    pts = points_in((0.05, 0.05, 0.05), (1.95, 0.95, 0.95), n=200)
    binding = rig.bind(pts)
    pose = rig.pose()
    bump_a, bump_b, t1 = (
        np.array([0.0, 0.0, 0.2]),
        np.array([0.1, 0.0, 0.0]),
        np.array([0.3, -0.2, 0.1]),
    )
    a_pts = va.copy()
    a_pts[0] += bump_a  # (0, 0, 0): a corner on no border
    pose.move("A", a_pts)  # leaf
    pose.move("P", vp + t1)  # internal
    center, scale = np.array([1.0, 0.5, 0.5]), 1.25
    pose.move("Q", center + scale * (vq - center))  # internal, one level up
    b_now = pose.leaf_points()["B"]
    b_pts = b_now.copy()
    b_pts[7] += bump_b  # (2, 1, 1)
    pose.move("B", b_pts)  # leaf
    leaf = pose.leaf_points()

    def carried(v):  # P's translation was made before Q's scale, which scales it too
        return center + scale * (v + t1 - center)

    expected_a = carried(va)
    expected_a[0] += (
        scale * bump_a
    )  # the leaf edit rides along with both parents, transformed by them
    np.testing.assert_allclose(leaf["A"], expected_a, atol=1e-9)
    expected_b = carried(vb)
    expected_b[7] += bump_b
    np.testing.assert_allclose(leaf["B"], expected_b, atol=1e-9)
    moved = binding.deform(leaf)  # the same binding: no coordinates recomputed for the mesh
    untouched = (pts[:, 0] > 0.3) & (
        pts[:, 0] < 1.7
    )  # away from both bumped corners: b = 1 regions excluded
    far = (
        untouched
        & (np.linalg.norm(pts - [0, 0, 0], axis=1) > 0.9)
        & (np.linalg.norm(pts - [2, 1, 1], axis=1) > 0.9)
    )
    np.testing.assert_allclose(moved[far], carried(pts[far]), atol=0.05)


@pytest.mark.parametrize("parent_coords", ["hc", "mvc", "gc"])
def test_edits_follow_a_parent_of_any_coordinates(parent_coords):
    """4.2.4: a leaf edit made before the parent moves is carried and transformed by the parent;
    with HC (defined inside only) through the lambda-displacement scheme."""
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vb, fb = hexa((1, 0, 0), (2, 1, 1))
    vp, fp = hexa((-0.5, -0.5, -0.5), (2.5, 1.5, 1.5))
    rig = Rig.from_meshes([("A", va, fa), ("B", vb, fb), ("P", vp, fp)],
                          per_cage={"A": {"parent": "P"}, "B": {"parent": "P"}, "P": {"coords": parent_coords}})  # fmt: skip
    pose = rig.pose()
    bump = np.array([0.15, -0.1, 0.2])
    a_pts = va.copy()
    a_pts[0] += bump  # a large edit compared with the HC grid: lambda carries it
    pose.move("A", a_pts)
    np.testing.assert_allclose(
        pose.leaf_points()["A"], a_pts, atol=1e-12
    )  # exactly where it was put
    angle = 0.6
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    center, t = np.array([1.0, 0.5, 0.5]), np.array([0.2, 0.1, -0.3])
    pose.move("P", (vp - center) @ rot.T * 1.1 + center + t)

    def carried(x):
        return (x - center) @ rot.T * 1.1 + center + t

    leaf = pose.leaf_points()
    np.testing.assert_allclose(leaf["A"], carried(a_pts), atol=1e-9)
    np.testing.assert_allclose(leaf["B"], carried(vb), atol=1e-9)


def test_hc_parent_must_contain_what_it_owns():
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vp, fp = hexa((0.2, -0.5, -0.5), (2.5, 1.5, 1.5))  # A's corners at x = 0 lie outside P
    with pytest.raises(
        InputError, match="cage P uses HC, defined inside only, but 4 of the cage vertices"
    ):
        Rig.from_meshes(
            [("A", va, fa), ("P", vp, fp)], per_cage={"A": {"parent": "P"}, "P": {"coords": "hc"}}
        )


def test_per_border_h():
    """Eq. 20 per border: a small h on one border narrows its blend region only, and S stays C1 there."""
    pts = points_in((0.02, 0.02, 0.02), (0.98, 0.98, 0.98), n=2000, seed=4)
    base = grid_rig(3, 1, 1)
    narrow = grid_rig(3, 1, 1, per_cage={"c100": {"borders": {"c000": 0.15}}})
    assert narrow.border_h(0, 1) == narrow.border_h(1, 0) == 0.15  # either side sets the border
    mid = pts + [1.0, 0.0, 0.0]  # in the middle cage
    b_base, b_narrow = base.bind(mid).b, narrow.bind(mid).b
    left = mid[:, 0] < 1.5
    assert (b_narrow[left] >= b_base[left] - 1e-12).all() and (
        b_narrow[left] > b_base[left] + 1e-3
    ).any()
    edge = narrow.bind(np.array([[1.0, 0.5, 0.5], [2.0, 0.4, 0.6]]) + [[1e-9, 0, 0], [-1e-9, 0, 0]])
    np.testing.assert_allclose(edge.b, 0.0, atol=1e-6)  # b still vanishes on both borders
    posed = _pose(narrow, "c100", lambda v: v[:, 0] > 1.5, [0.3, 0.4, 0.1])
    for x, y, z in ((1.0, 0.3, 0.4), (1.0, 0.5, 0.5), (2.0, 0.4, 0.6)):
        _, dl, dr = _one_sided(narrow, posed, np.array([[x, y, z]]), axis=0)
        assert np.abs(dl - dr).max() < 2e-3
    with pytest.raises(UsageError, match="not adjacent"):
        grid_rig(3, 1, 1, per_cage={"c000": {"borders": {"c200": 0.3}}})
    with pytest.raises(UsageError, match="set different h for their border"):
        grid_rig(
            3,
            1,
            1,
            per_cage={"c000": {"borders": {"c100": 0.3}}, "c100": {"borders": {"c000": 0.4}}},
        )


def test_distance_coordinates_can_be_overridden():
    """Eq. 16's d defaults to MVC in convex join cages; HC may be forced. Both keep S exact at rest and C1."""
    pts = points_in((0.6, 0.6, 0.1), (1.4, 1.4, 0.9), n=200, seed=5)
    meshes = [(f"c{i}{j}0", *hexa((i, j, 0), (i + 1, j + 1, 1))) for i in (0, 1) for j in (0, 1)]
    auto, hc = Rig.from_meshes(meshes), Rig.from_meshes(meshes, distance="hc")
    assert auto._distance_kind(int(auto.boundary[0][0])) == "mvc" and hc._distance_kind(0) == "hc"
    posed = _pose(auto, "c100", lambda v: v[:, 0] > 1.5, [0.3, 0.4, 0.1])
    a, h = auto.bind(pts), hc.bind(pts)
    np.testing.assert_allclose(h.deform({}), pts, atol=1e-9)
    assert np.abs(a.deform(posed) - h.deform(posed)).max() > 1e-4  # a different blend
    _, dl, dr = _one_sided(hc, posed, np.array([[1.0, 0.4, 0.6]]), axis=0)
    assert np.abs(dl - dr).max() < 2e-3
    with pytest.raises(UsageError, match="unknown distance coordinates"):
        Rig(auto.vertices, auto.all_cages, distance="gc")


@pytest.mark.parametrize("coords", ["mvc", "gc"])
def test_moving_one_vertex_updates_only_its_reach(coords):
    """Deformed.move updates the points whose weights use the vertex (and its GC faces) and agrees
    with a full deform; in a 4-cage row a corner of the first cage reaches the first two cages only."""
    from suture.pipeline.cages import Deformed

    rig = grid_rig(4, 1, 1, coords)
    pts = points_in((0.02, 0.02, 0.02), (3.98, 0.98, 0.98), n=800, seed=9)
    bd = rig.bind(pts)
    posed = posed_all(rig, lambda v: v * [1.0, 1.1, 0.9])
    live = Deformed(bd, posed)
    before = live.points.copy()
    c = rig.cages[rig.by_name["c000"]]
    k = int(np.argmin(np.linalg.norm(rig.vertices[c.points] - [0, 0, 0], axis=1)))
    target = posed["c000"][k] + [0.2, -0.1, 0.3]
    after = live.move("c000", k, target).copy()
    posed["c000"][k] = target
    np.testing.assert_allclose(after, bd.deform(posed), atol=1e-12)
    changed = np.abs(after - before).max(1) > 0
    assert changed.any() and (pts[changed, 0] < 2.0).all()
    with pytest.raises(UsageError, match="has 8 points"):
        live.move("c000", 8, target)


def test_hierarchy_errors():
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vp, fp = hexa((-1, -1, -1), (2, 2, 2))
    vq, fq = hexa((-2, -2, -2), (3, 3, 3))
    with pytest.raises(InputError, match="cycle"):
        Rig.from_meshes(
            [("A", va, fa), ("P", vp, fp), ("Q", vq, fq)],
            per_cage={"A": {"parent": "P"}, "P": {"parent": "Q"}, "Q": {"parent": "P"}},
        )
    vb, fb = hexa((1, 0, 0), (2, 1, 1))
    with pytest.raises(InputError, match="has two parents"):
        Rig.from_meshes(
            [("A", va, fa), ("B", vb, fb), ("P", vp, fp), ("Q", vq, fq)],
            per_cage={"A": {"parent": "P"}, "B": {"parent": "Q"}},
        )


@pytest.mark.parametrize("name", ["prism4", "bar3", "grid12", "two_level"])
def test_fixture_rigs_bind_and_reproduce(fixtures, name):
    from suture.pipeline.cages.stage import read_description

    desc = fixtures / "cages" / f"{name}.json"
    rig = Rig.load(
        fixtures / "cages" / f"{name}.usda",
        per_cage=read_description(desc) if desc.exists() else None,
    )
    leaf = rig.vertices[np.unique(np.concatenate([c.faces.ravel() for c in rig.cages]))]
    lo, hi = leaf.min(0), leaf.max(0)
    p = points_in(lo + 0.2 * (hi - lo) / 3, hi - 0.2 * (hi - lo) / 3, n=60)
    inside = rig.leaf_of(p) >= 0
    bd = rig.bind(p[inside])
    np.testing.assert_allclose(bd.deform({}), p[inside], atol=1e-9)
