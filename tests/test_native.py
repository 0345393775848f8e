"""The native core: accessor decoding, bounds checks, welding, rasterization."""

from __future__ import annotations

import base64
import json
import subprocess
import sys

import numpy as np
import pytest
from suture import _native
from suture.pipeline.core.weld import weld, weld_indices, weld_wide


def write_gltf(tmp_path, blob: bytes, accessors: list, views: list, name: str = "t.gltf"):
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
            }
        ],
        "bufferViews": views,
        "accessors": accessors,
    }
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_normalized_strided_accessor(tmp_path):
    # Two interleaved VEC2 unsigned-byte normalized values with an 8-byte stride.
    blob = bytes([0, 255, 9, 9, 9, 9, 9, 9, 51, 102, 9, 9, 9, 9, 9, 9])
    p = write_gltf(tmp_path, blob, [{"bufferView": 0, "componentType": 5121, "normalized": True, "count": 2, "type": "VEC2"}],
                   [{"buffer": 0, "byteLength": 16, "byteStride": 8}])  # fmt: skip
    doc = _native.load_gltf(str(p), False, False)
    a = doc.accessor_float(0)
    np.testing.assert_array_equal(a, np.array([[0, 1], [0.2, 0.4]], np.float32))


def test_signed_normalized_clamps_to_minus_one(tmp_path):
    blob = np.array([-128, -127, 127, 0], np.int8).tobytes()
    p = write_gltf(tmp_path, blob, [{"bufferView": 0, "componentType": 5120, "normalized": True, "count": 4, "type": "SCALAR"}],
                   [{"buffer": 0, "byteLength": 4}])  # fmt: skip
    a = _native.load_gltf(str(p), False, False).accessor_float(0)[:, 0]
    np.testing.assert_array_equal(a, np.float32([-1, -1, 1, 0]))


def test_sparse_accessor_overrides_base(tmp_path):
    base = np.arange(6, dtype=np.float32).tobytes()
    idx = np.array([1, 4], np.uint16).tobytes()
    vals = np.array([10, 40], np.float32).tobytes()
    blob = base + idx + vals
    acc = {
        "bufferView": 0, "componentType": 5126, "count": 6, "type": "SCALAR",
        "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5123}, "values": {"bufferView": 2}},
    }  # fmt: skip
    views = [
        {"buffer": 0, "byteLength": 24},
        {"buffer": 0, "byteOffset": 24, "byteLength": 4},
        {"buffer": 0, "byteOffset": 28, "byteLength": 8},
    ]
    a = _native.load_gltf(
        str(write_gltf(tmp_path, blob, [acc], views)), False, False
    ).accessor_float(0)[:, 0]
    np.testing.assert_array_equal(a, np.float32([0, 10, 2, 3, 40, 5]))


@pytest.mark.parametrize(
    "acc, message",
    [
        ({"bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3"}, "data reads 60 bytes but its bufferView holds 36"),
        ({"bufferView": 0, "byteOffset": 40, "componentType": 5126, "count": 1, "type": "SCALAR"}, "data reads 44 bytes"),
        ({"bufferView": 3, "componentType": 5126, "count": 1, "type": "SCALAR"}, "bufferView 3 does not exist"),
        ({"bufferView": 0, "componentType": 1234, "count": 1, "type": "SCALAR"}, "componentType"),
        ({"componentType": 5126, "count": 3, "type": "SCALAR",
          "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5125}, "values": {"bufferView": 0}}}, "sparse index"),
    ],
)  # fmt: skip
def test_out_of_range_accessors_raise(tmp_path, acc, message):
    blob = np.full(9, 2**31, np.uint32).tobytes()
    p = write_gltf(tmp_path, blob, [acc], [{"buffer": 0, "byteLength": 36}])
    with pytest.raises(_native.FormatError, match=message):
        _native.load_gltf(str(p), False, False).accessor_float(0)


def test_missing_accessor_and_image_raise(tmp_path):
    p = write_gltf(tmp_path, b"\0" * 4, [], [{"buffer": 0, "byteLength": 4}])
    doc = _native.load_gltf(str(p), False, False)
    with pytest.raises(_native.FormatError, match="accessor 0 does not exist"):
        doc.accessor_indices(0)
    with pytest.raises(_native.FormatError, match="image 2 does not exist"):
        doc.image_bytes(2)


def test_native_loader_refuses_escaping_uri(tmp_path):
    (tmp_path / "outside.bin").write_bytes(b"\0" * 4)
    inner = tmp_path / "in"
    inner.mkdir()
    p = inner / "t.gltf"
    p.write_text(
        json.dumps(
            {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 4, "uri": "../outside.bin"}]}
        )
    )
    with pytest.raises(_native.FormatError, match="outside the input's folder|escapes"):
        _native.load_gltf(str(p), False, False)
    assert _native.load_gltf(str(p), False, True) is not None


def test_weld_first_occurrence_and_negative_zero():
    pts = np.array([[0, 0, 0], [1, 2, 3], [-0.0, 0, 0], [1, 2, 3], [5, 5, 5]], np.float64)
    first, inverse = weld(pts)
    np.testing.assert_array_equal(first, [0, 1, 4])
    np.testing.assert_array_equal(inverse, [0, 1, 0, 1, 2])


def test_weld_indices_is_weld_wide_of_the_columns():
    """Index columns welded by first occurrence give weld_wide's (first, inverse) exactly: one
    column, a repeated column, two and five different ones, sparse and dense values."""
    rng = np.random.default_rng(3)
    for n, values in ((1, 1), (50, 3), (2000, 40), (5000, 100_000)):
        a, b = rng.integers(0, values, n), rng.integers(0, 7, n)
        for cols in ([a], [a, a.copy()], [a, b], [a, b, a, b[::-1].copy(), a % 5]):
            want = weld_wide(np.stack(cols, axis=1).astype(np.float64))
            got = weld_indices(cols)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
            assert got[0].dtype == want[0].dtype and got[1].dtype == want[1].dtype


def test_rasterize_covers_texel_centers_once():
    # Two triangles tiling a 4x4 square: every texel is covered exactly once.
    xy = np.array([[[0, 0], [4, 0], [4, 4]], [[0, 0], [4, 4], [0, 4]]], np.float64)
    tri, bary = _native.rasterize(xy, 4, 4)
    assert (tri >= 0).all()
    np.testing.assert_allclose(bary.sum(axis=2), 1.0, atol=1e-6)
    # Texel (i=3, j=0) center (3.5, 0.5) lies in triangle 0 with barycentrics (1/8, 3/4, 1/8).
    assert tri[0, 3] == 0
    np.testing.assert_allclose(bary[0, 3], [0.125, 0.75, 0.125], atol=1e-6)


def test_mutated_glb_never_crashes(tmp_path, fixtures):
    """Random byte corruptions of a valid GLB: the loader raises or loads, the process survives."""
    code = r"""
import sys, numpy as np
from pathlib import Path
import suture.pipeline
from suture.pipeline.ingest import load
from suture.pipeline.core.errors import SutureError
src = Path(sys.argv[1]).read_bytes()
rng = np.random.default_rng(7)
out = Path(sys.argv[2])
ok = bad = 0
for k in range(300):
    b = bytearray(src)
    for _ in range(rng.integers(1, 8)):
        b[rng.integers(0, len(b))] = rng.integers(0, 256)
    if k % 5 == 0:
        b = b[: rng.integers(1, len(b))]
    p = out / f"m{k}.glb"
    p.write_bytes(bytes(b))
    try:
        load(p)
        ok += 1
    except SutureError:
        bad += 1
print(ok, bad)
"""
    r = subprocess.run(
        [sys.executable, "-c", code, str(fixtures / "torus.glb"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    ok, bad = map(int, r.stdout.split())
    assert ok + bad == 300 and bad > 0


def test_sewing_kernels_check_every_index():
    """Malformed sewing tables raise FormatError when the native table is built (every bound the sampler
    relies on is checked once, there) and in the cage kernel; they never crash."""
    import numpy as np
    from suture import _native

    tex = np.zeros((4, 4, 3), np.float32)
    cells = np.zeros((5, 5), np.int32)
    count = np.zeros((5, 5), np.int32)
    quads = np.zeros((5, 5), np.uint8)
    pos = np.zeros((1, 2, 3, 2))
    texel = np.zeros((1, 3), np.int64)
    pair = np.zeros(1, np.int32)
    to_twin = np.zeros((1, 2, 2, 3))
    seg = np.zeros((1, 2, 4))
    frame = np.zeros((1, 2, 2, 2))
    charts = np.zeros((4, 4), np.int32)
    pair_charts = np.zeros((1, 2), np.int32)
    uv = np.full((3, 2), 0.5)
    ns = dict(ns_pos=np.zeros((1, 3, 2)), ns_tri=np.array([[0, 1, 2]], np.int32),
              ns_start=np.array([0, 1, 2, 3], np.int32), ns_texel=np.array([0, 1, 2], np.int64),
              ns_weight=np.ones(3), ns_frame=np.array([-1, 0, 1], np.int32))  # fmt: skip
    ok = dict(texel=texel, pair=pair, cell_start=cells, quadrants=quads, segment=seg, chart=charts,
              width=4, **ns)  # fmt: skip

    none = np.zeros(1, np.int32)

    def table(entries=none, cell_count=count, **over):
        a = {**ok, **over}
        return _native.SewingTable(a["width"], 4, a["cell_start"], cell_count, a["quadrants"], entries, pos,
                                   a["texel"], a["pair"], to_twin, a["segment"], frame, a["chart"],
                                   pair_charts, 1.5, *(a[k] for k in ns))  # fmt: skip

    def call(**kwargs):
        return _native.sew_sample(tex, 0, 0, table(**kwargs), uv)

    assert call().shape == (3, 3)
    assert call(entries=np.array([2], np.int32)).shape == (
        3,
        3,
    )  # 2 * (1 + 0): non-shared triangle 0
    bad_count = count.copy()
    bad_count[2, 2] = 9  # a list past the entries
    for kwargs, message in (
        ({"cell_count": bad_count}, "sewing cell list out of range"),
        ({"entries": np.array([7], np.int32)}, "sewing entry out of range"),  # triangle 3 of 1 shared and 1 non-shared
        ({"entries": np.array([-9], np.int32)}, "sewing entry out of range"),  # seam instance 8 of 2
        ({"texel": np.array([[0, 0, 99]], np.int64)}, "sewing texel out of range"),
        ({"pair": np.array([4], np.int32)}, "sewing pair out of range"),
        ({"ns_tri": np.array([[0, 1, 3]], np.int32)}, "non-shared triangle vertex out of range"),  # vertex 3 of 3
        ({"ns_start": np.array([0, 2, 1, 3], np.int32)}, "non-shared vertex rows out of range"),  # going backwards
        ({"ns_start": np.array([0, 1, 2, 4], np.int32)}, "non-shared vertex rows out of range"),  # past the rows
        ({"ns_texel": np.array([0, 1, 16], np.int64)}, "non-shared texel out of range"),  # texel 16 of 4 x 4
        ({"ns_frame": np.array([-1, 0, 2], np.int32)}, "non-shared frame out of range"),  # seam instance 2 of 2
        ({"ns_weight": np.ones(2)}, "non-shared triangle arrays disagree in length"),
        ({"cell_start": np.zeros((4, 5), np.int32)}, "sewing cells do not match the texture size"),
        ({"quadrants": np.zeros((5, 4), np.uint8)}, "sewing cells do not match the texture size"),
        ({"width": 5}, "sewing cells do not match the texture size"),
        ({"width": -1}, "bad sewing table size"),
        ({"segment": np.zeros((2, 2, 4))}, "sewing triangle arrays disagree in length"),
        ({"chart": np.zeros((4, 5), np.int32)}, "sewing chart map does not match the texture size"),
    ):  # fmt: skip
        with pytest.raises(_native.FormatError, match=message):
            table(**kwargs)  # refused when the table is built, before any sampling
    good = table()
    assert (good.width, good.height) == (4, 4)
    wrong = np.zeros((5, 4, 3), np.float32)  # not the table's texture size
    with pytest.raises(_native.FormatError, match="sewing cells do not match the texture size"):
        _native.sew_sample(wrong, 0, 0, good, uv)
    with pytest.raises(_native.FormatError, match="texture must have 1 to 16 channels"):
        _native.sew_sample(np.zeros((4, 4, 17), np.float32), 0, 0, good, uv)
    w = np.zeros(4)
    with pytest.raises(_native.FormatError, match="weight block out of range"):
        _native.apply_blocks(w, np.zeros(2, np.int64), np.zeros(2, np.int64), np.array([[0, 2, 0, 2, 1]], np.int64),
                             np.zeros((3, 3)), np.zeros((2, 3)), False)  # fmt: skip


def test_sewing_table_keeps_its_arrays(fixtures):
    """The native sewing table holds the arrays it was built from and reads them in place: with the
    only Python references to them gone and their memory handed out again, sampling is unchanged."""
    import gc

    from suture.pipeline import ingest, seams

    cmap = seams.ContinuityMap(ingest.load(fixtures / "torus.glb").meshes[0], 128, 128)
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 1, (20000, 2))
    tex = rng.random((128, 128, 3)).astype(np.float32)
    before = cmap.sample(uv, tex), cmap.filters(uv)
    assert {1, 2} <= set(before[1].tolist())  # shared and non-shared triangles are read
    cmap._native_table = cmap._pack()  # positions, frames, ...: arrays only the native table holds
    gc.collect()
    junk = [np.full(1 << k, -1, np.int64) for k in range(8, 20) for _ in range(4)]
    np.testing.assert_array_equal(cmap.sample(uv, tex), before[0])
    np.testing.assert_array_equal(cmap.filters(uv), before[1])
    del junk


def test_add_columns_moves_the_picked_columns_and_checks_its_bounds():
    """Deformed.move's kernel: out[rows] += W[:, j] * vec for each (block, column) pick."""
    import numpy as np
    from suture import _native

    w = np.arange(6, dtype=float)  # one block: 3 rows x 2 columns
    rows = np.array([4, 0, 2], np.int64)
    table = np.array([[0, 3, 0, 2, 0]], np.int64)
    out = np.zeros((5, 3))
    _native.add_columns(
        w, rows, table, np.array([[0, 1]], np.int64), np.array([[1.0, 2.0, 0.0]]), out
    )
    np.testing.assert_array_equal(out[[4, 0, 2], 0], [1.0, 3.0, 5.0])  # column 1 of the block
    np.testing.assert_array_equal(out[[4, 0, 2], 1], [2.0, 6.0, 10.0])
    assert not out[[1, 3]].any()
    for picks, tab, r in (
        (np.array([[1, 0]]), table, rows),  # no block 1
        (np.array([[0, 2]]), table, rows),  # no column 2
        (np.array([[0, 0]]), np.array([[0, 3, 0, 2, 2]]), rows),  # weights past the end
        (np.array([[0, 0]]), table, np.array([4, 0, 7])),  # a row past the points
    ):
        with pytest.raises(_native.FormatError, match="add_columns"):
            _native.add_columns(w, r.astype(np.int64), tab.astype(np.int64), picks.astype(np.int64),
                                np.zeros((1, 3)), out)  # fmt: skip


def test_seam_cells_lists_the_face_side_and_refuses_bad_input():
    """A seam instance is listed in the cells near it on its face's side, not where bilinear is exact."""
    import numpy as np
    from suture import _native

    chart = np.full((8, 8), -1, np.int32)
    chart[:, :4] = 0  # chart 0 covers the texel columns 0..3, its edge at x = 4
    seg = np.array([[4.0, 0.0, 4.0, 8.0]])
    cells, inst = _native.seam_cells(seg, np.array([[2.0, 4.0]]), chart, 1.5)
    j, i = cells // 9 - 1, cells % 9 - 1
    assert (inst == 0).all() and len(cells)
    assert (i + 0.5 <= 4.0).all()  # every listed cell reaches x <= 4, the face's side
    inner = (j >= 0) & (j <= 6)  # cells off the image's edge have corners outside every chart
    assert (
        inner.sum() == 7 and (i[inner] == 3).all()
    )  # i <= 2: four chart texels, bilinear is exact
    flipped, _ = _native.seam_cells(seg, np.array([[6.0, 4.0]]), chart, 1.5)  # face on the right
    fi, fj = flipped % 9 - 1, flipped // 9 - 1
    assert set(fi[(fj >= 0) & (fj <= 6)].tolist()) == {3, 4, 5}  # within 1.5 + 0.75 of x = 4
    with pytest.raises(_native.FormatError, match="not finite"):
        _native.seam_cells(np.array([[np.nan, 0, 1, 1]]), np.zeros((1, 2)), chart, 1.5)
    with pytest.raises(_native.FormatError, match="disagree"):
        _native.seam_cells(seg, np.zeros((2, 2)), chart, 1.5)


def test_cell_lists_group_entries_by_cell_and_refuse_bad_input():
    """The counting sort of the cells' lists: the (cell, entry)-sorted order an argsort gives, each
    cell's run start (0 when empty), count and OR of quadrant bits."""
    import numpy as np
    from suture import _native

    rng = np.random.default_rng(3)
    n, n_cells = 5000, 300
    cell = rng.integers(0, n_cells, n).astype(np.int32)
    cell[cell == 7] = 8  # cell 7 lists nothing
    bits = rng.integers(0, 16, n).astype(np.uint8)
    entry = rng.integers(-50, 2000, n).astype(np.int32)
    start, count, quadrants, sorted_ = _native.cell_lists(cell, bits, entry, n_cells)
    order = np.lexsort((entry, cell))
    assert np.array_equal(sorted_, entry[order])
    assert np.array_equal(count, np.bincount(cell, minlength=n_cells))
    first = np.cumsum(count) - count
    assert np.array_equal(start, np.where(count > 0, first, 0)) and start[7] == 0 and count[7] == 0
    want = np.zeros(n_cells, np.uint8)
    np.bitwise_or.at(want, cell, bits)
    assert np.array_equal(quadrants, want) and quadrants.dtype == np.uint8
    assert [len(a) for a in _native.cell_lists(cell[:0], bits[:0], entry[:0], 4)] == [4, 4, 4, 0]
    for bad, message in (
        ((np.array([4], np.int32), bits[:1], entry[:1], 4), "cell out of range"),
        ((np.array([-1], np.int32), bits[:1], entry[:1], 4), "cell out of range"),
        ((cell[:2], bits[:1], entry[:2], n_cells), "disagree"),
        ((cell[:1], bits[:1], entry[:1], 0), "bad cell list size"),
    ):
        with pytest.raises(_native.FormatError, match=message):
            _native.cell_lists(*bad)


def test_near_texels_are_the_trustworthy_texels_whose_square_the_seam_crosses_on_its_face_side():
    """near_texels against a direct test of every texel: its chart, the segment meeting the square
    of half-side 1 around its centre, its centre on the face's side; and bad input refused."""
    import numpy as np
    from suture import _native

    rng = np.random.default_rng(5)
    chart_of = rng.integers(-1, 3, (12, 14)).astype(np.int32)
    a = rng.uniform(-2, 15, (40, 2))
    b = a + rng.uniform(-4, 4, (40, 2))
    b[:5, 0] = a[:5, 0]  # vertical segments: no run along x
    third = a + rng.uniform(-3, 3, (40, 2))
    chart = rng.integers(0, 3, 40).astype(np.int32)
    inst, texel = _native.near_texels(a, b, third, chart, chart_of, 1.0)
    want = []
    for k in range(40):
        ab = b[k] - a[k]
        face = ab[0] * (third[k, 1] - a[k, 1]) - ab[1] * (third[k, 0] - a[k, 0])
        for j in range(12):
            for i in range(14):
                c = np.array([i + 0.5, j + 0.5])
                t = np.linspace(0, 1, 4001)[:, None] * ab + a[k]  # the segment, densely
                meets = (np.abs(t - c) <= 1.0 + 1e-12).all(axis=1).any()
                side = ab[0] * (c[1] - a[k, 1]) - ab[1] * (c[0] - a[k, 0])
                if chart_of[j, i] == chart[k] and meets and side * face >= 0:
                    want.append((k, j * 14 + i))
    got = list(zip(inst.tolist(), texel.tolist(), strict=True))
    # sampling the segment can miss a square it only grazes: every sampled hit is found, and at most
    # a few grazing ones more
    assert len(want) >= 20 and set(want) <= set(got) and len(got) - len(want) <= 3
    assert got == sorted(got)
    with pytest.raises(_native.FormatError, match="not finite"):
        _native.near_texels(a * np.nan, b, third, chart, chart_of, 1.0)
    with pytest.raises(_native.FormatError, match="disagree"):
        _native.near_texels(a, b[:3], third, chart, chart_of, 1.0)
    with pytest.raises(_native.FormatError, match="radius"):
        _native.near_texels(a, b, third, chart, chart_of, -1.0)


def test_texel_paths_go_around_the_wall_and_refuse_bad_offsets():
    """The gap path search: shortest 4-connected paths through the allowed texels that never step
    across the wall polyline, 8-connected on request, none when the wall cuts the way, and bad offsets
    or texels raise instead of reading out of bounds."""
    import numpy as np
    from suture import _native

    w = 5  # a 5 x 5 image; texel j * 5 + i
    grid = np.arange(25, dtype=np.int64)
    wall = np.array([[2.0, 0.0], [2.0, 3.0]])  # x = 2 from the top down to y = 3
    diag = np.array([0, 6, 12], np.int64)  # a diagonal chain of texels

    def run(start, goal, allowed, line, diagonal=False):
        paths, at = _native.texel_paths(
            np.array([start], np.int64), np.array([goal], np.int64), allowed,
            np.array([0, len(allowed)], np.int64), line, np.array([0, len(line)], np.int64), w,
            diagonal,
        )  # fmt: skip
        assert at.tolist() == [0, len(paths)]
        return paths.tolist()

    # from (1, 0) to (2, 0): round the bottom of the wall, 4-adjacent steps only
    path = run(1, 2, grid, wall)
    assert path[0] == 1 and path[-1] == 2 and len(path) == 8
    steps = np.diff(path)
    assert set(np.abs(steps).tolist()) <= {1, 5}
    assert all(
        not (a % w == 1 and b % w == 2 and a // w < 3)
        for a, b in zip(path[:-1], path[1:], strict=True)
    )
    assert run(1, 2, grid, np.zeros((0, 2))) == [1, 2]  # no wall: one step
    assert run(0, 12, diag, np.zeros((0, 2))) == []  # only diagonal neighbours
    assert run(0, 12, diag, np.zeros((0, 2)), diagonal=True) == [0, 6, 12]
    assert run(1, 2, grid, np.array([[2.0, 0.0], [2.0, 5.0]])) == []  # the wall cuts the image
    assert run(7, 7, grid[:0], wall) == [7]
    # several searches at once give what each gives alone
    paths, at = _native.texel_paths(
        np.array([1, 0], np.int64), np.array([2, 12], np.int64), np.r_[grid, diag],
        np.array([0, 25, 28], np.int64), np.r_[wall, np.zeros((0, 2))], np.array([0, 2, 2], np.int64),
        w, True,
    )  # fmt: skip
    assert paths[at[1] : at[2]].tolist() == [0, 6, 12] and at[1] - at[0] >= 4
    one = np.array([0], np.int64)
    bad = [
        dict(allowed_at=np.array([0, 26], np.int64)),  # past the end of allowed
        dict(allowed_at=np.array([1, 25], np.int64)),
        dict(line_at=np.array([0, 3], np.int64)),
        dict(line_at=np.array([0], np.int64)),
        dict(allowed=np.r_[grid[:-1], -4]),
        dict(line=np.array([[np.nan, 0.0], [1.0, 1.0]])),
        dict(goal=np.array([1 << 60], np.int64)),
    ]
    for change in bad:
        args = dict(start=one, goal=np.array([2], np.int64), allowed=grid,
                    allowed_at=np.array([0, 25], np.int64), line=wall,
                    line_at=np.array([0, 2], np.int64), width=w)  # fmt: skip
        args.update(change)
        with pytest.raises(_native.FormatError, match="texel path"):
            _native.texel_paths(**args)


def test_gap_polygons_walk_from_cap_to_cap_and_refuse_bad_input():
    """The native gap walk on one corner of a chart: two seam edges meet at seam vertex 10, each
    shared triangulation stops short of it with a cap; the gap's ring is the first cap, the seam
    vertex (its texels, the other chart's through the seam's frame), the second cap and the texel path
    back (4-adjacent, through the associated texels no strip holds), with its two cap pieces; bad
    kinds, offsets, texels or segments raise instead of reading out of bounds."""
    import numpy as np
    from suture import _native

    # an 8 x 8 image, texel j * 8 + i; chart 0 left of x = 4 and above y = 4
    seg = np.array([
        [[0, 4, 4, 4], [4, 8, 0, 8]],  # pair 0: chart 0's bottom edge; its twin in chart 1
        [[4, 4, 4, 0], [8, 8, 4, 8]],  # pair 1: chart 0's right edge
    ], float)  # fmt: skip
    verts = np.array([[5, 10], [10, 6]], np.int64)
    charts = np.array([[0, 1], [0, 1]], np.int32)
    kind = np.zeros((4, 2), np.int8)
    tu, pq = np.zeros((4, 2, 2)), np.zeros((4, 2, 2), np.int64)
    kind[0, 1], tu[0, 1], pq[0, 1] = 2, (0.5, 0.5), (25, 26)  # instance 0's cap near vertex 10
    kind[2, 0], tu[2, 0], pq[2, 0] = 2, (0.5, 0.5), (11, 19)  # instance 2's
    own_at, own = np.array([0, 2, 2, 4, 4], np.int64), np.array([25, 26, 11, 19], np.int64)
    assoc_at, assoc = np.array([0, 2, 2, 4, 4], np.int64), np.array([26, 27, 19, 27], np.int64)
    value_v, value_at = np.array([10], np.int64), np.array([0, 2], np.int64)
    value_texel, value_chart = np.array([27, 40], np.int64), np.array([0, 1], np.int32)
    chart = np.zeros((8, 8), np.int32)
    args = dict(segments=seg, vertices=verts, charts=charts, kind=kind, tu=tu, pq=pq, own_at=own_at,
                own=own, assoc_at=assoc_at, assoc=assoc, value_v=value_v, value_at=value_at,
                value_texel=value_texel, value_chart=value_chart, chart=chart)  # fmt: skip
    xy, vlen, ve, rec, piece_at, pieces, failed = _native.gap_polygons(**args)
    assert failed == 0
    # one polygon: chart, first vertex, vertices, first entry row, rows, ring vertices
    assert rec.tolist() == [[0, 0, 6, 0, 9, 6]]
    assert xy.tolist() == [[2, 4], [4, 4], [4, 2], [3.5, 2.5], [3.5, 3.5], [2.5, 3.5]]
    assert vlen.tolist() == [2, 2, 2, 1, 1, 1]
    assert ve.tolist() == [
        [25, 0.5, -1], [26, 0.5, -1],  # the caps: their own texels, weighted by u
        [27, 1, -1], [40, 1, 1],  # the seam vertex: chart 1's texel through pair 0 into chart 0
        [11, 0.5, -1], [19, 0.5, -1],
        [19, 1, -1], [27, 1, -1], [26, 1, -1],  # the path from the second cap's texel to the first's
    ]  # fmt: skip
    assert piece_at.tolist() == [0, 2] and pieces.tolist() == [(1 * 2) | 0, (3 * 2) | 0]
    no_values = dict(args, value_v=np.zeros(0, np.int64), value_at=np.zeros(1, np.int64),
                     value_texel=np.zeros(0, np.int64), value_chart=np.zeros(0, np.int32))  # fmt: skip
    assert _native.gap_polygons(**no_values)[6] == 1  # a seam vertex without a value: no polygon
    bad = [
        dict(kind=np.where(kind == 2, 5, kind).astype(np.int8)),
        dict(own=np.array([25, 26, 11, 64], np.int64)),
        dict(own_at=np.array([0, 2, 2, 4, 5], np.int64)),
        dict(assoc_at=np.array([0, 3, 2, 4, 4], np.int64)),
        dict(assoc=np.array([26, 27, -1, 27], np.int64)),
        dict(pq=np.where(pq == 19, 99, pq)),
        dict(value_texel=np.array([27, 1 << 40], np.int64)),
        dict(value_v=np.array([10, 9], np.int64), value_at=np.array([0, 1, 2], np.int64)),
        dict(segments=np.where(seg == 8, np.nan, seg)),
        dict(vertices=verts[:1]),
    ]
    for change in bad:
        with pytest.raises(_native.FormatError, match="gap"):
            _native.gap_polygons(**{**args, **change})


def test_strip_closings_nearest_first_around_chain_segments_and_checks_ranges():
    """The strips' closings: per pair end the first three own-to-twin segments by rank sum (own rank
    first within a sum) that cross the seam edge and no chain segment of the pair; a pair without twin
    points gets none; bad ranks, segments or offsets raise instead of reading out of bounds."""
    import numpy as np
    from suture import _native

    # pair 0: seam edge (0, 0) - (10, 0), own points above it, twin points below, and a chain segment
    # 6 - 7 at y = 0.5 from x = 0 to 1.8 that blocks the closings from own point 0 to twins 3 and 4
    pts = np.array([[1, 1], [3, 1], [5, 1], [1, -1], [3, -1], [5, -1], [0, 0.5], [1.8, 0.5]], float)
    axis = np.array([[[0, 0], [10, 0]], [[0, 0], [10, 0]]], float)
    rank = np.full((2, 2, 2, 8), -1, np.int64)  # [end, own / twin, pair, rank]
    rank[0, 0, 0, :3], rank[0, 1, 0, :3] = (0, 1, 2), (3, 4, 5)  # from the edge's first end
    rank[1, 0, 0, :3], rank[1, 1, 0, :3] = (2, 1, 0), (5, 4, 3)
    rank[:, 0, 1, 0] = 1  # pair 1: one own point, no twin
    segs = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [6, 7]], np.int64)
    seg_at = np.array([0, 5, 5], np.int64)
    options, ranks, found = _native.strip_closings(pts, axis, rank, segs, seg_at)
    assert found.tolist() == [[3, 3], [0, 0]]
    assert options[0, 0].tolist() == [[1, 3], [0, 5], [1, 4]]  # (0, 3) and (0, 4) cross 6 - 7
    assert ranks[0, 0].tolist() == [[1, 0], [0, 2], [1, 1]]
    assert options[0, 1].tolist() == [[2, 5], [2, 4], [1, 5]]
    assert ranks[0, 1].tolist() == [[0, 0], [0, 1], [1, 0]]
    assert (options[1] == -1).all() and (ranks[1] == 0).all()
    no_block = _native.strip_closings(pts, axis, rank, segs[:4], np.array([0, 4, 4], np.int64))
    assert no_block[0][0, 0].tolist() == [[0, 3], [0, 4], [1, 3]]
    bad = [
        (pts, axis, np.where(rank == 5, 8, rank), segs, seg_at),
        (pts, axis, rank, np.where(segs == 7, -1, segs), seg_at),
        (pts, axis, rank, segs, np.array([0, 6, 5], np.int64)),
        (pts, axis, rank, segs, np.array([0, 5], np.int64)),
        (pts, axis[:1], rank, segs, seg_at),
    ]
    for args in bad:
        with pytest.raises(_native.FormatError, match="strip closing"):
            _native.strip_closings(*args)


def test_points_covered_only_by_their_own_triangles_and_checks_ranges():
    """A strip's left-out texel counts as covered only strictly inside one of its own triangles."""
    import numpy as np
    from suture import _native

    corners = np.array([[[0, 0], [4, 0], [0, 4]], [[10, 10], [10, 14], [14, 10]]], float)  # ccw, cw
    pts = np.array([[1, 1], [11, 11], [11, 11], [2, 0], [5, 5]], float)
    lo = np.array([0, 1, 0, 0, 0], np.int64)
    hi = np.array([1, 2, 1, 2, 2], np.int64)
    got = _native.points_covered(pts, corners, lo, hi, 1e-9)
    # inside; inside its own (clockwise) triangle; not in the range given; on an edge; outside
    assert got.tolist() == [1, 1, 0, 0, 0]
    for a, b in [(np.array([0] * 5), np.array([3] * 5)), (np.array([1] * 5), np.array([0] * 5)),
                 (np.array([-1] * 5), np.array([1] * 5)), (lo[:4], hi[:4])]:  # fmt: skip
        with pytest.raises(_native.FormatError, match="covered"):
            _native.points_covered(pts, corners, a.astype(np.int64), b.astype(np.int64), 1e-9)


def test_bilinear_and_lambert_kernels_check_their_input():
    """The shading kernels: texel centres read their texel exactly, wraps fold indices as numpy's
    scene.bilinear did, Lambert writes only the hit rows, and bad input raises instead of reading
    out of bounds."""
    import numpy as np
    from suture import _native

    tex = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)  # row 0 at the top
    uv = np.array([[0.125, 0.75], [0.875, 0.25], [1.125, 0.75], [-0.125, 0.75]])
    got = _native.bilinear(tex, uv, 0, 0)
    assert got[0].tolist() == tex[0, 0].tolist() and got[1].tolist() == tex[1, 3].tolist()
    assert got[2].tolist() == tex[0, 0].tolist()  # repeat: one texel past the right edge
    assert got[3].tolist() == tex[0, 3].tolist()
    assert _native.bilinear(tex, uv[3:], 1, 1)[0].tolist() == tex[0, 0].tolist()  # clamp
    assert _native.bilinear(tex, uv[3:], 2, 2)[0].tolist() == tex[0, 0].tolist()  # mirror
    with pytest.raises(_native.FormatError, match="bad wrap"):
        _native.bilinear(tex, uv, 3, 0)
    with pytest.raises(_native.FormatError, match="float32 or float64"):
        _native.bilinear(tex.astype(np.int32), uv, 0, 0)
    out = np.zeros((3, 4), np.float32)
    rec = np.zeros((3, 3), np.float32)
    normal = np.tile(np.array([0, 0, 1], np.float32), (3, 1))
    ones, zeros = np.ones(3, np.float32), np.zeros(3, np.float32)
    _native.lambert(out, np.array([1], np.int64), np.full((1, 3), 0.5, np.float32), np.ones((3, 3), np.float32),
                    rec, normal, ones, zeros, [0.0, 0.0, 2.0], 0.3, 0.9)  # fmt: skip
    np.testing.assert_allclose(out[1], [0.6, 0.6, 0.6, 1.0], rtol=1e-6)  # 0.5 x (0.3 + 0.9)
    assert not out[[0, 2]].any()
    with pytest.raises(_native.FormatError, match="row out of range"):
        _native.lambert(out, np.array([3], np.int64), np.zeros((1, 3), np.float32), rec, rec, normal,
                        ones, zeros, [0.0, 0.0, 2.0], 0.3, 0.9)  # fmt: skip
    with pytest.raises(_native.FormatError, match="disagree"):
        _native.lambert(out, np.array([0], np.int64), np.zeros((1, 3), np.float32), rec[:2], rec,
                        normal, ones, zeros, [0.0, 0.0, 2.0], 0.3, 0.9)  # fmt: skip
    # one albedo for every row (a row stride of 0) and the background written around the hit rows
    rows = np.array([1, 2], np.int64)
    one = np.broadcast_to(np.full(3, 0.5, np.float32), (2, 3))
    filled = np.full((3, 4), 7.0, np.float32)
    _native.lambert(filled, rows, one, np.ones((3, 3), np.float32), rec, normal, ones, zeros,
                    [0.0, 0.0, 2.0], 0.3, 0.9, 2, [0.1, 0.2, 0.3, 0.5])  # fmt: skip
    np.testing.assert_allclose(filled[1:], [[0.6, 0.6, 0.6, 1.0]] * 2, rtol=1e-6)
    assert filled[0].tolist() == np.float32([0.1, 0.2, 0.3, 0.5]).tolist()
    with pytest.raises(_native.FormatError, match="ascend"):
        _native.lambert(filled, rows[::-1].copy(), one, np.ones((3, 3), np.float32), rec, normal, ones,
                        zeros, [0.0, 0.0, 2.0], 0.3, 0.9, 2, [0.0, 0.0, 0.0, 1.0])  # fmt: skip


def test_ray_generators_fill_the_callers_buffers_and_refuse_small_ones():
    import numpy as np
    from suture import _native

    p = np.zeros((2, 3))
    n = np.tile(np.array([0, 0, 1], np.float32), (2, 1))
    keys = np.array([1, 2], np.uint32)
    o, d = np.full((9, 3), 7.0, np.float32), np.full((9, 3), 7.0, np.float32)
    _native.ao_rays(p, n, keys, 4, o, d)
    np.testing.assert_allclose(np.linalg.norm(d[:8], axis=1), 1.0, rtol=1e-6)
    assert (d[:8, 2] >= 0).all() and (
        o[:8] == 0
    ).all()  # the hemisphere of the normal, from the point
    assert (o[8] == 7).all() and (d[8] == 7).all()  # rows past points * k are left alone
    far, front = np.zeros(8, np.float32), np.zeros(8, np.uint8)
    _native.light_rays(p, n, keys, 4, [0.0, 0.0, 5.0], 0.5, o, d, far, front)
    assert ((far > 4.4) & (far < 5.6)).all() and front.all()
    # a light sample behind the surface is shadowed without a ray: tfar -1
    _native.light_rays(p, n, keys, 4, [0.0, 0.0, -5.0], 0.5, o, d, far, front)
    assert (far == -1).all() and not front.any()
    with pytest.raises(_native.FormatError, match="ray buffers too small"):
        _native.ao_rays(p, n, keys, 5, o, d)
    with pytest.raises(_native.FormatError, match="ray buffers too small"):
        _native.light_rays(p, n, keys, 4, [0.0, 0.0, 5.0], 0.5, o, d, far[:7], front)


def test_upsample_evaluates_an_interpolated_uv_off_its_chart():
    """Two samples of one cluster on either arm of a U-shaped chart: their midpoint's UV falls in the gap
    between the arms, so upsample leaves it to evaluate instead of interpolating a texel of no chart."""
    import numpy as np
    from suture import _native

    f = np.zeros((2, 8), np.float32)  # position, normal, uv
    f[:, 5] = 1.0
    f[0, 6:8], f[1, 6:8] = (0.1, 0.5), (0.9, 0.5)
    key = np.array([[1, 0, 0, 1], [1, 0, 0, 1]], np.int32)  # hit, cluster 0, look 0, lit
    chart = np.full((4, 4), -1, np.int32)
    chart[:, [0, 3]] = 7  # the U's arms; cluster 0 lies in chart 7
    args = dict(cluster_chart=np.array([7], np.int32), look_off=np.zeros(1, np.int64),
                look_w=np.array([4], np.int32), look_h=np.array([4], np.int32), uv=6)  # fmt: skip
    _, _, kinds = _native.upsample(f, key, 2, 1, 3, False, chart_map=chart.reshape(-1), **args)
    assert kinds.tolist() == [0, 2, 0]
    chart[:, :] = 7  # a chart without the gap: the midpoint is interpolated
    out, _, kinds = _native.upsample(f, key, 2, 1, 3, False, chart_map=chart.reshape(-1), **args)
    assert kinds.tolist() == [0, 1, 0] and np.allclose(out[1, 6:8], (0.5, 0.5))
    none = np.zeros(0, np.int32)
    _, _, kinds = _native.upsample(
        f, key, 2, 1, 3, False, none, none, np.zeros(0, np.int64), none, none
    )
    assert kinds.tolist() == [0, 1, 0]  # no chart maps: no check
    with pytest.raises(_native.FormatError, match="chart map out of range"):
        _native.upsample(f, key, 2, 1, 3, False, chart_map=chart.reshape(-1)[:8], **args)


def test_components_match_scipy():
    """chart_ids' native union-find labels components as scipy's connected_components does."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(0)
    for n, m in ((1, 0), (10, 0), (50, 30), (1000, 900), (20000, 30000)):
        a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        count, labels = _native.components(n, a, b)
        want = connected_components(coo_matrix((np.ones(m), (a, b)), shape=(n, n)), directed=False)
        assert count == want[0] and np.array_equal(labels, want[1])
    with pytest.raises(ValueError, match="node out of range"):
        _native.components(3, np.array([0, 3]), np.array([1, 2]))


def test_lighting_between_takes_ao_and_shadow_only_where_the_neighbours_qualify():
    """A new sample's AO and shadow ratios come from its previous-level neighbours when at least two
    distinct ones are hit, lit as it is, in its region, smooth with its first hit and alike in lighting
    (code 3); the ratios are the qualifying neighbours' means. Else one term may (1: AO, from neighbours
    lit or not; 2: the shadow ratio) when the lighting that term alone gives is alike."""
    import numpy as np
    from suture import _native

    # a 2 x 2 level: position, normal, facet normal, UV, AO, shadow (13 columns); a flat floor at z = 0
    f = np.zeros((4, 13), np.float32)
    f[:, 0:2] = [[0, 0], [2, 0], [0, 2], [2, 2]]
    f[:, 5] = f[:, 8] = 1.0
    f[:, 11] = [0.8, 0.82, 0.84, 0.86]  # AO
    f[:, 12] = [0.0, 0.0, 0.1, 0.1]  # shadow ratio
    key = np.tile(np.array([1, 0, 0, 1], np.int32), (4, 1))  # hit, cluster 0, look 0, lit
    sample = np.zeros((1, 13), np.float32)
    sample[0, 0:2] = (1, 1)  # the centre of the 3 x 3 level: row 1, column 1
    sample[0, 5] = sample[0, 8] = 1.0
    skey = np.array(
        [[5, 3, 0, 1]], np.int32
    )  # another triangle and render cluster (a chart boundary)
    geo = dict(min_cos=np.cos(np.radians(20)), max_slope=np.sin(np.radians(10)), max_contrast=0.06)

    def run(f=f, key=key, sample=sample, skey=skey, region=None, **kw):
        ok, r = _native.lighting_between(
            f, key, 2, 2, np.array([4]), sample, skey, region, **{**geo, **kw}
        )
        return int(ok[0]), r[0]

    ok, r = run()
    assert ok == 3 and np.allclose(r, (0.83, 0.05))
    lit = key.copy()
    lit[[0, 1, 2], 3] = (
        0  # three neighbours in shadow, the sample lit: one qualifies for both terms,
    )
    ok, r = run(key=lit)  # all four for AO, alike beside their darkest shadow ratio (0.1)
    assert ok == 1 and np.isclose(r[0], 0.83)
    lit[2, 3] = 1  # two qualify: their means
    ok, r = run(key=lit)
    assert ok == 3 and np.allclose(r, (0.85, 0.1))
    wall = sample.copy()
    wall[0, 2] = 1.0  # the sample a step above the floor: a depth step to every neighbour
    assert run(sample=wall)[0] == 0
    dark = f.copy()
    dark[3, 11] = (
        0.2  # one neighbour much darker in AO: the lighting changes faster than the grid, and
    )
    ok, r = run(
        f=dark
    )  # so does the AO term; the shadow ratios 0 and 0.1 beside AO 0.2 differ by 0.043
    assert ok == 2 and np.isclose(r[1], 0.05)
    dark[2, 12] = dark[3, 12] = 0.3  # and now the shadow ratios too
    assert run(f=dark)[0] == 0
    # one qualifying lit neighbour (the others across a depth step), its AO far from theirs: no term from
    # two; the shadow ratio from one where min_shadow allows it, that ratio is 0 or 1 and no hit neighbour
    # is lit otherwise
    alone = f.copy()  # in an umbra: the sample and every neighbour unlit
    alone[3, 11], alone[3, 12] = 0.2, 1.0
    alone[[0, 1, 2], 2] = 1.0  # lifted off the floor: steps between them and the sample
    umbra, unlit = key.copy(), skey.copy()
    umbra[:, 3] = unlit[:, 3] = 0
    assert run(f=alone, key=umbra, skey=unlit)[0] == 0
    ok, r = run(f=alone, key=umbra, skey=unlit, min_shadow=1)
    assert ok == 2 and np.isclose(r[1], 1.0)
    penumbra = alone.copy()
    penumbra[3, 12] = 0.5
    assert run(f=penumbra, key=umbra, skey=unlit, min_shadow=1)[0] == 0
    boundary = umbra.copy()
    boundary[0, 3] = 1  # a lit neighbour beside: a shadow boundary at hand
    assert run(f=alone, key=boundary, skey=unlit, min_shadow=1)[0] == 0
    region = np.array([0, 0, 0, 1], np.int64)  # render cluster 3 lies in another asset cluster
    assert run(region=region)[0] == 0
    region[3] = 0
    assert run(region=region)[0] == 3
    assert run(min_neighbours=5)[0] == 0
    unlit = skey.copy()
    unlit[0, 3] = 0  # an unlit sample among lit neighbours: no shadow ratio from them; their AO is
    ok, r = run(skey=unlit)  # judged beside full shadow, where 0.8 and 0.86 still look alike
    assert ok == 1 and np.isclose(r[0], 0.83)
    spread = f.copy()
    spread[:, 11] = [
        0.5,
        0.55,
        0.6,
        0.7,
    ]  # alike beside the lit neighbours' shadow, not beside full shadow
    assert run(f=spread)[0] == 3 and run(f=spread, skey=unlit)[0] == 0
    # an edge sample (row 0, column 1) names its two neighbours twice: both must qualify
    ok, r = _native.lighting_between(f, key, 2, 2, np.array([1]), sample, skey, **geo)
    assert ok[0] == 3 and np.allclose(r, (0.81, 0.0))
    one = key.copy()
    one[0, 3] = 0
    assert _native.lighting_between(f, one, 2, 2, np.array([1]), sample, skey, **geo)[0][0] == 1
    with pytest.raises(_native.FormatError, match="sample out of range"):
        _native.lighting_between(f, key, 2, 2, np.array([9]), sample, skey, **geo)


def test_hit_attributes_are_numpys_barycentric_sums_to_the_bit():
    """(1 - u - v) a + u b + v c of each hit triangle's corners, natively, in numpy's order of operations
    (float32 and float64 corners, any attribute width), and refused out of range."""
    rng = np.random.default_rng(8)
    t = rng.integers(0, 500, 3000).astype(np.int64)
    u = rng.random(3000, dtype=np.float32) * 0.6
    v = rng.random(3000, dtype=np.float32) * 0.4
    uu, vv = u.astype(np.float64)[:, None], v.astype(np.float64)[:, None]
    for corners in (
        rng.normal(size=(500, 3, 3)) * 50,
        rng.random((500, 3, 2)),
        rng.random((500, 3, 3), np.float32),
    ):
        a = corners[t].astype(np.float64)
        want = (1 - uu - vv) * a[:, 0] + uu * a[:, 1] + vv * a[:, 2]
        got = _native.hit_attributes(corners, t, u, v, 2)
        assert got.dtype == np.float64 and np.array_equal(got, want)
    with pytest.raises(_native.FormatError, match="out of range"):
        _native.hit_attributes(corners, np.array([500], np.int64), u[:1], v[:1])
    with pytest.raises(_native.FormatError, match="disagree"):
        _native.hit_attributes(corners, t, u[:5], v)
