"""Seam pairs and Eq. 7's transformations: inverses, endpoints, travelling across a seam."""

from __future__ import annotations

import numpy as np
from suture.pipeline import ingest
from suture.pipeline.core.model import Indexed, Mesh
from suture.pipeline.core.topology import seam_edge_count, seam_mask
from suture.pipeline.seams import seam_pairs


def _inside(tri: np.ndarray, p: np.ndarray) -> bool:
    a, b, c = tri
    m = np.array([b - a, c - a]).T
    w = np.linalg.solve(m, p - a)
    return bool(w.min() > -1e-9 and w.sum() < 1 + 1e-9)


def test_pairs_cover_every_seam_and_transforms_invert(fixtures):
    mesh = ingest.load(fixtures / "torus.glb").meshes[0]
    sp = seam_pairs(mesh)
    assert len(sp) == seam_edge_count(mesh) > 0
    fwd, back = sp.matrices(True), sp.matrices(False)
    np.testing.assert_allclose(fwd @ back, np.broadcast_to(np.eye(3), fwd.shape), atol=1e-9)
    h = lambda p: np.c_[p, np.ones(len(p))]  # noqa: E731
    np.testing.assert_allclose(np.einsum("eij,ej->ei", fwd, h(sp.a0))[:, :2], sp.a1, atol=1e-9)
    np.testing.assert_allclose(np.einsum("eij,ej->ei", fwd, h(sp.b0))[:, :2], sp.b1, atol=1e-9)


def _grid(n: int, rng, split: float, extra: int = 0):
    """A shuffled n x n grid of triangles (``extra`` of them repeated flipped: non-manifold edges)
    whose corners each leave the shared UV at the rate ``split`` for a copy (half of them equal in
    value, half moved)."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    pts = np.stack([u.ravel(), v.ravel(), 0 * u.ravel()], 1)
    k = np.arange(n - 1)
    a = (k[:, None] * n + k[None, :]).ravel()
    tri = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    tri = tri[rng.permutation(len(tri))]
    tri = np.concatenate([tri, tri[:extra, ::-1]]).astype(np.int32)
    idx = tri.reshape(-1).astype(np.int64)
    values = np.stack([u.ravel(), v.ravel()], 1)
    moved = rng.random(len(idx)) < split
    copies = values[idx[moved]] + rng.choice([0.0, 0.5], size=(int(moved.sum()), 1))
    idx[moved] = len(values) + np.arange(int(moved.sum()))
    uv = Indexed(np.concatenate([values, copies]), idx)
    return Mesh(name="grid", points=pts, triangles=tri, material=0, uv_sets={"st": uv})


def test_pairs_equal_every_interior_edge_compared(fixtures):
    """seam_pairs groups only the edges at vertices with split UVs: the same seams, in the same
    order, as comparing both sides of every interior edge (``seam_mask``), also where one end of an
    edge is split (a cut's tip), faces are flipped or edges non-manifold, and split UVs equal."""
    rng = np.random.default_rng(3)
    meshes = [ingest.load(fixtures / "torus.glb").meshes[0]]
    meshes += [
        _grid(12, rng, split, extra) for split in (0.0, 0.005, 0.05, 0.5) for extra in (0, 20)
    ]
    compared = 0
    for mesh in meshes:
        h0, h1, seam = seam_mask(mesh, mesh.uv_sets["st"])
        sp = seam_pairs(mesh)
        np.testing.assert_array_equal(sp.f0, h0[seam] // 3)
        np.testing.assert_array_equal(sp.f1, h1[seam] // 3)
        corners = mesh.uv_sets["st"].corners()
        nxt = lambda h: h - h % 3 + (h % 3 + 1) % 3  # noqa: E731
        np.testing.assert_array_equal(sp.a0, corners[h0[seam]])
        np.testing.assert_array_equal(sp.b0, corners[nxt(h0[seam])])
        ends = {tuple(sorted(e)) for e in sp.vertices.tolist()}
        assert len(ends) == len(sp)
        compared += len(sp)
    assert compared > 200
    assert len(seam_pairs(meshes[1])) == 0  # no split UVs, no seams


def test_travel_lands_inside_the_twin_chart(fixtures):
    mesh = ingest.load(fixtures / "torus.glb").meshes[0]
    sp = seam_pairs(mesh)
    st = mesh.uv_sets["st"].corners().reshape(-1, 3, 2)
    rng = np.random.default_rng(0)
    checked = 0
    for k in rng.choice(len(sp), 40, replace=False):
        a, b = sp.a0[k], sp.b0[k]
        d = b - a
        length = np.linalg.norm(d)
        if length < 1e-4:
            continue
        tri = st[sp.f0[k]]
        normal = np.array([d[1], -d[0]]) / length
        if _inside(tri, a + 0.5 * d + 1e-3 * length * normal):
            normal = -normal  # step to the side away from the own chart
        t = rng.uniform(0.3, 0.7)
        p = a + t * d + 1e-3 * length * normal
        out, _, e = sp.travel(p[None], side=0)
        if e[0] != k:
            continue  # another seam instance is nearer to this point
        twin = sp.a1[k] + t * (sp.b1[k] - sp.a1[k])  # the matching point on s'
        assert np.linalg.norm(out[0] - twin) < 2e-3 * length * max(
            1.0, np.linalg.norm(sp.b1[k] - sp.a1[k]) / length
        )
        assert _inside(st[sp.f1[k]], out[0])  # just inside the twin chart's face
        checked += 1
    assert checked >= 10


def test_seams_measure_reports_plain_and_dilated(fixtures, run):
    import json

    r = run("seams", "measure", fixtures / "torus.glb", "--json")
    assert r.code == 0, r.err
    (m,) = json.loads(r.out)["meshes"]
    plain, dilated, sewn = m["plain_bilinear"], m["dilation_2px"], m["continuity_map"]
    assert sewn["rms"] < 1e-3 and sewn["max"] < 1e-3 and sewn["edges_above_1"] == 0
    assert m["baked"]["rms"] < dilated["rms"]  # gutters from the twin chart beat ordinary dilation
    assert m["seam_edges"] == 293 and plain["samples"] > 4 * 293
    # The baked field is smooth, so what differs across a seam is the gutter the filter reads.
    assert plain["rms"] > 10 and dilated["rms"] < plain["rms"]
    assert 0 <= plain["edges_above_1"] <= 1 and plain["max"] <= 255
    r = run("seams", "measure", fixtures / "no_uv.obj")
    assert (
        r.code == 3 and "no mesh with seams and a base-colour texture" in r.err
    )  # the input's fault


def test_dilation_fills_only_the_gutter():
    from suture.pipeline.seams.texels import dilate

    tex = np.zeros((8, 8, 3), np.float32)
    mask = np.zeros((8, 8), bool)
    mask[2:6, 2:6] = True
    tex[mask] = 0.5
    out = dilate(tex, mask, 2)
    assert np.array_equal(out[mask], tex[mask])  # covered texels untouched
    assert np.allclose(out[1, 2:6], 0.5) and np.allclose(out[0, 2:6], 0.5)  # two rings filled


def test_travelers_map_border_texels_land_in_the_twin_chart(fixtures):
    from suture.pipeline.seams.travelers import build

    mesh = ingest.load(fixtures / "torus.glb").meshes[0]
    tm = build(mesh, 256, 256, border=2)
    border = tm.seam >= 0
    assert border.sum() > 500
    assert not (border & tm.inside).any()  # the border lies outside the charts only
    j, i = np.nonzero(border)
    centers = np.stack([(i + 0.5) / 256, 1 - (j + 0.5) / 256], 1)
    out, _, moved = tm.travel(centers, np.tile([1.0, 0.0], (len(centers), 1)))
    assert moved.all()
    oi = np.clip((out[:, 0] * 256).astype(int), 0, 255)
    oj = np.clip(((1 - out[:, 1]) * 256).astype(int), 0, 255)
    landed = tm.inside[oj, oi]
    assert landed.mean() > 0.9  # corners where seams meet can land in another gutter
    # Points inside a chart do not travel.
    ci, cj = np.nonzero(tm.inside.T)
    _, _, still = tm.travel(np.stack([(ci[:50] + 0.5) / 256, 1 - (cj[:50] + 0.5) / 256], 1))
    assert not still.any()


def test_travelers_map_on_corpus_assets(corpus):
    from suture.pipeline.seams.travelers import build

    for rel in (
        "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb",
        "common-3d-test-models/data/spot_zip/spot/spot_triangulated.obj",
    ):
        mesh = ingest.load(corpus / rel).meshes[0]
        tm = build(mesh, 512, 512)
        j, i = np.nonzero(tm.seam >= 0)
        out, _, _ = tm.travel(np.stack([(i + 0.5) / 512, 1 - (j + 0.5) / 512], 1))
        oi = np.clip((out[:, 0] * 512).astype(int), 0, 511)
        oj = np.clip(((1 - out[:, 1]) * 512).astype(int), 0, 511)
        assert tm.inside[oj, oi].mean() > 0.9, rel


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, parameter) of points p (n, 2) to segments a-b (e, 2): arrays (n, e)."""
    ab = b - a
    t = (
        np.einsum("ned,ed->ne", p[:, None, :] - a[None], ab)
        / np.maximum((ab * ab).sum(1), 1e-300)[None]
    )
    t = np.clip(t, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - q, axis=2), t


def _texture(asset, mesh):
    from suture.pipeline.core.images import read_texture

    return read_texture(asset.textures[asset.materials[mesh.material].base_color.texture])[..., :3]


def _continuity_checks(asset):
    from suture.pipeline.core.sampling import bilinear
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.texels import sample_points

    mesh = asset.meshes[0]
    tex = _texture(asset, mesh)
    h, w = tex.shape[:2]
    cmap = ContinuityMap(mesh, w, h)
    p0, p1, _ = sample_points(cmap.pairs, w, h)
    value_range = float(tex.max() - tex.min())
    sewn = np.abs(cmap.sample(p0, tex).astype(np.float64) - cmap.sample(p1, tex)).max()
    plain = np.abs(bilinear(tex, p0) - bilinear(tex, p1)).max()
    assert sewn < 1e-5 * value_range  # continuous across every seam
    assert plain > 1e-5 * value_range  # and plain bilinear is not
    # Inside a chart, away from the border, the sampler is plain bilinear bit for bit.
    jj, ii = np.nonzero(cmap.inside)
    pick = np.random.default_rng(0).choice(len(jj), min(2000, len(jj)), replace=False)
    jj, ii = jj[pick], ii[pick]
    uv = np.stack([(ii + 0.75) / w, 1 - (jj + 0.75) / h], 1)
    far = np.ones(len(uv), bool)
    for a, b in ((cmap.pairs.a0, cmap.pairs.b0), (cmap.pairs.a1, cmap.pairs.b1)):
        d, _ = _segment_distance(uv * [w, h], a * [w, h], b * [w, h])
        far &= d.min(axis=1) > 3
    assert far.sum() > 100
    assert np.array_equal(cmap.sample(uv[far], tex), bilinear(tex, uv[far]).astype(np.float32))
    # So it is next to the border, in every cell whose four texels lie in one chart and that no seam
    # crosses: the edge of that region is where the sewing triangles take over, continuously.
    c = cmap.table.chart
    same = (c[:-1, :-1] >= 0) & (c[:-1, :-1] == c[:-1, 1:])
    same &= (c[:-1, :-1] == c[1:, :-1]) & (c[:-1, :-1] == c[1:, 1:])
    jj, ii = np.nonzero(same)
    from scipy.spatial import cKDTree

    px = lambda q: np.stack([q[:, 0] * w, (1 - q[:, 1]) * h], 1)  # noqa: E731
    a = np.concatenate([px(cmap.pairs.a0), px(cmap.pairs.a1)])
    b = np.concatenate([px(cmap.pairs.b0), px(cmap.pairs.b1)])
    steps = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / 0.25), 1).astype(int)
    t = np.concatenate([np.linspace(0, 1, n + 1) for n in steps])
    k = np.repeat(np.arange(len(a)), steps + 1)
    d, _ = cKDTree(a[k] + t[:, None] * (b[k] - a[k])).query(np.stack([ii + 1.0, jj + 1.0], 1))
    near, crossed = d < 3, d <= 0.75 + 0.125  # points 0.25 apart: within 0.125 of the segment
    jj, ii = jj[near & ~crossed], ii[near & ~crossed]
    assert len(jj) > 100
    f = np.random.default_rng(1).uniform(0, 1, (len(jj), 2))
    uv = np.stack([(ii + 0.5 + f[:, 0]) / w, 1 - (jj + 0.5 + f[:, 1]) / h], 1)
    assert np.array_equal(cmap.sample(uv, tex), bilinear(tex, uv).astype(np.float32))
    _continuous_inside_charts(cmap, mesh, tex)


def _continuous_inside_charts(cmap, mesh, tex, n: int = 300_000, step: float = 0.05):
    """Within the faces along seams the sampler has no jumps: every step of ``step`` pixels whose
    change exceeds 1e-3 of the value range is bisected 30 times, and what is left of a jump is its size
    while a continuous change shrinks to nothing (the edges between bilinear cells and sewing
    triangles are segments of the triangulations). Near seam vertices the non-shared triangulation
    holds every point (no fallback), and at most 1 step in 20,000 there jumps (where a shared
    triangulation could not be closed at its ends and covers its convex hull)."""
    from scipy.spatial import cKDTree

    h, w = tex.shape[:2]
    uv = mesh.uv_sets["st"].corners().reshape(-1, 3, 2)
    rng = np.random.default_rng(2)
    f = rng.choice(np.unique(np.concatenate([cmap.pairs.f0, cmap.pairs.f1])), n)
    p = np.einsum("nk,nkd->nd", rng.dirichlet([1, 1, 1], n), uv[f])
    d = (np.einsum("nk,nkd->nd", rng.dirichlet([1, 1, 1], n), uv[f]) - p) * [w, h]
    length = np.linalg.norm(d, axis=1)
    keep = length > 2 * step  # q stays inside the same face
    p, d, length = p[keep], d[keep], length[keep]
    q = p + d / length[:, None] * step / [w, h]
    to_px = lambda x: x * [w, -h] + [0, h]  # noqa: E731
    ends = np.concatenate([cmap.pairs.a0, cmap.pairs.b0, cmap.pairs.a1, cmap.pairs.b1])
    corner, _ = cKDTree(to_px(ends)).query(to_px(p))
    away = corner > 2.0
    assert away.sum() > len(p) // 2 and (~away).sum() > 1000
    how = cmap.filters(p[~away])
    assert (how == 2).mean() > 0.05 and not (how == 3).any()  # non-shared triangles, no fallback
    tol = 1e-3 * float(tex.max() - tex.min())

    def change(a, b):
        return np.abs(cmap.sample(a, tex).astype(np.float64) - cmap.sample(b, tex)).max(axis=1)

    suspect = change(p, q) > tol
    a, b, near = p[suspect], q[suspect], ~away[suspect]
    for _ in range(30):
        m = 0.5 * (a + b)
        left = change(a, m) >= change(m, b)
        a, b = np.where(left[:, None], a, m), np.where(left[:, None], m, b)
    left = change(a, b)
    jumps = left > tol
    assert not (jumps & ~near).any(), (
        f"{(jumps & ~near).sum()} jumps, the largest {left.max():.4f} at {to_px(a[jumps & ~near])[:3]}"
    )
    assert (jumps & near).sum() <= (~away).sum() / 20_000, (
        f"{(jumps & near).sum()} jumps near corners"
    )


def test_continuity_map_is_continuous_on_the_fixtures(fixtures):
    for name in ("torus.glb", "capsule/capsule.gltf"):
        _continuity_checks(ingest.load(fixtures / name))


def test_continuity_map_is_continuous_on_corpus_assets(corpus):
    _continuity_checks(ingest.load(corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"))


def test_continuity_map_api(fixtures, tmp_path, run):
    from suture.pipeline import seams

    a = tmp_path / "a"
    assert run("ingest", fixtures / "torus.glb", "-o", a).code == 0
    cmap = seams.ContinuityMap.load(a / "asset.usda")
    sp = cmap.pairs
    t = 0.4
    on0 = sp.a0 + t * (sp.b0 - sp.a0)
    on1 = sp.a1 + t * (sp.b1 - sp.a1)
    v0, v1 = cmap.sample(on0), cmap.sample(on1)
    assert v0.shape == (len(sp), 3) and v0.dtype == np.float32  # the RGB texture's channels
    assert np.abs(v0 - v1).max() < 1e-6
    other = np.zeros((cmap.height, cmap.width, 3), np.float32) + 0.25
    np.testing.assert_allclose(
        cmap.sample(on0, texture=other), 0.25, atol=1e-6
    )  # another texture of the atlas
    out, d = cmap.travel(on0 + 0.0, np.tile([1.0, 0.0], (len(on0), 1)))
    assert out.shape == on0.shape and d.shape == on0.shape


def test_seams_bake_keeps_chart_texels(fixtures, tmp_path, run):
    from suture.pipeline.core.images import read_image
    from suture.pipeline.seams import ContinuityMap

    out = tmp_path / "padded.png"
    r = run("seams", "bake", fixtures / "torus.glb", "-o", out)
    assert r.code == 0, r.err
    cmap = ContinuityMap.load(fixtures / "torus.glb")
    baked = read_image(out)
    assert (
        np.abs(baked[cmap.inside] - cmap.texture[cmap.inside]).max() < 1 / 255 + 1e-6
    )  # only 8-bit rounding
    border = cmap.travelers().seam >= 0
    assert (
        np.abs(baked[border] - cmap.texture[border]).mean() > 0.05
    )  # the black gutter got content
    assert run("seams", "bake", fixtures / "torus.glb", "-o", out).code == 2  # exists, no --force


def _off_seam_worst(cmap, tex, delta: float) -> tuple[float, np.ndarray]:
    """(the largest difference, as a fraction of the value range, between the map at a seam sample
    point moved ``delta`` pixels off its seam instance, either way, and the map at its twin point on the
    other instance; the filters of the moved points)."""
    from suture.pipeline.seams.texels import sample_points

    w, h = cmap.width, cmap.height
    pr = cmap.pairs
    p0, p1, edge = sample_points(pr, w, h)
    value_range = float(tex.max() - tex.min())
    worst, how = 0.0, []
    for here, twin, a, b in ((p0, p1, pr.a0, pr.b0), (p1, p0, pr.a1, pr.b1)):
        d = (b - a)[edge] * [w, h]
        normal = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1)[:, None]
        ref = cmap.sample(twin, tex).astype(np.float64)
        for sign in (1.0, -1.0):
            moved = here + sign * delta * normal / [w, h]
            worst = max(worst, float(np.abs(cmap.sample(moved, tex) - ref).max()) / value_range)
            how.append(cmap.filters(moved))
    return worst, np.concatenate(how)


def test_points_just_off_a_seam_end_read_the_seam_value(fixtures):
    """A point a hair off a seam, outside its chart next to a seam vertex, lies in no sewing triangle
    (the gap triangles stop at the chart's border): the sampler reads the triangles at its nearest seam
    point, so it agrees with the twin point across the seam (it used to take the mean of both
    instances' bilinear values there, up to 78/255 away on CesiumMan)."""
    for name in ("torus.glb", "capsule/capsule.gltf"):
        asset = ingest.load(fixtures / name)
        from suture.pipeline.seams.sewing import ContinuityMap

        tex = _texture(asset, asset.meshes[0])
        cmap = ContinuityMap(asset.meshes[0], tex.shape[1], tex.shape[0])
        worst, how = _off_seam_worst(cmap, tex, 1e-7)
        assert worst <= 1e-5, (name, worst)
        assert (how == 5).sum() > 400 and not (how == 3).any(), (name, np.bincount(how))


def test_points_just_off_cesiumman_seams_read_the_seam_value(corpus):
    """On CesiumMan, 1e-7 px off every seam sample point (both sides, both ways) is within 1e-5 of the
    range of its twin (6.2e-6: the steepest gap triangles change by 60x the range per pixel), and the
    float32 roundings of the seam points (what the viewer's GPU gets, good to 6e-5 px) within 1/255
    (0.38/255; 77.8/255 while such points took the mean fallback)."""
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.texels import sample_points

    asset = ingest.load(corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb")
    tex = _texture(asset, asset.meshes[0])
    cmap = ContinuityMap(asset.meshes[0], tex.shape[1], tex.shape[0])
    worst, how = _off_seam_worst(cmap, tex, 1e-7)
    assert worst <= 1e-5 and (how == 5).sum() > 1000 and not (how == 3).any(), worst
    p0, p1, _ = sample_points(cmap.pairs, cmap.width, cmap.height)
    assert len(p0) == 21_221
    f32 = [p.astype(np.float32).astype(np.float64) for p in (p0, p1)]
    d = np.abs(cmap.sample(f32[0], tex) - cmap.sample(f32[1], tex).astype(np.float64)).max(axis=1)
    assert d.max() < 1 / 255 and not (cmap.filters(np.vstack(f32)) == 3).any(), d.max() * 255
