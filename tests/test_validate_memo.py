"""Rule results kept by content (``validate.memo``): an asset folder and the GLB it was ingested from
share the mesh rules' results and seam pairs within a process; other content is computed again;
kept arrays stay within the budget."""

from __future__ import annotations

import numpy as np
import pytest
from suture.pipeline import export, ingest
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate import ValidateOptions, memo
from suture.pipeline.validate.rules import geometry
from suture.pipeline.validate.rules import suture as suture_rules
from suture.pipeline.validate.stage import validate_in_order


@pytest.fixture(autouse=True)
def _empty(monkeypatch):
    monkeypatch.setattr(memo, "_kept", {})
    monkeypatch.setattr(memo, "_held", 0)


def test_digest_tells_dtype_shape_and_bytes_apart():
    a = np.arange(12, dtype=np.int64)
    assert memo.digest(a) == memo.digest(a.copy())
    assert memo.digest(a[::2]) == memo.digest(np.ascontiguousarray(a[::2]))
    others = [a.astype(np.int32), a.reshape(4, 3), a + (np.arange(12) == 5), a[:11]]
    assert len({memo.digest(a), *map(memo.digest, others)}) == 5
    assert memo.digest(a, a) != memo.digest(np.concatenate([a, a]))
    assert memo.digest(np.zeros((0, 3))) != memo.digest(np.zeros((0, 2)))


def test_remembered_computes_once_per_content_and_keeps_within_budget(monkeypatch):
    calls = []
    one = memo.remembered("x", b"k1", lambda: calls.append(1) or (3, 4))
    assert one == (3, 4) and memo.remembered("x", b"k1", lambda: calls.append(2)) == (3, 4)
    assert memo.remembered("y", b"k1", lambda: calls.append(3) or 5) == 5  # another rule
    assert calls == [1, 3]
    monkeypatch.setattr(memo, "BUDGET", 10_000)
    big = [memo.remembered("a", bytes([i]), lambda: np.zeros(500)) for i in range(4)]  # 4 KB each
    assert all(b.nbytes == 4000 for b in big)
    assert memo._held <= 10_000 and [k for k in memo._kept if k[0] == "a"] == [
        ("a", b"\2"),
        ("a", b"\3"),
    ]
    huge = memo.remembered("a", b"h", lambda: np.zeros(5000))  # over the budget: never kept
    assert huge.nbytes == 40_000 and ("a", b"h") not in memo._kept and memo._held <= 10_000


def test_a_folder_and_its_glb_share_the_mesh_rules(fixtures, tmp_path, monkeypatch):
    """The GLB's meshes are the folder's arrays: each rule computes once for both, and the findings
    are those of computing each; a mesh with other points is computed again."""
    glb = tmp_path / "torus.glb"
    glb.write_bytes((fixtures / "torus.glb").read_bytes())
    folder = tmp_path / "torus"
    ingest_file(glb, folder)
    calls = {"nm": 0, "deg": 0, "pairs": 0}
    nm, deg, pairs = geometry._non_manifold, geometry._degenerate, suture_rules.seams.seam_pairs

    def count(key, fn):
        def counted(*args):
            calls[key] += 1
            return fn(*args)

        return counted

    monkeypatch.setattr(geometry, "_non_manifold", count("nm", nm))
    monkeypatch.setattr(geometry, "_degenerate", count("deg", deg))
    monkeypatch.setattr(suture_rules.seams, "seam_pairs", count("pairs", pairs))
    opts = ValidateOptions()
    shared = validate_in_order([folder, glb], opts)
    assert calls == {"nm": 1, "deg": 1, "pairs": 1}
    assert len(pairs(ingest.load(glb).meshes[0], "st")) > 0  # the torus has seams

    alone = []
    for p in (folder, glb):
        memo._kept.clear()
        alone.append(validate_in_order([p], opts)[0])
    memo._kept.clear()
    assert calls == {"nm": 3, "deg": 3, "pairs": 3}
    for a, b in zip(shared, alone, strict=True):
        assert (a.rules, a.findings) == (b.rules, b.findings)

    # one point moved: another mesh for the geometry rules (the seam pairs read no positions)
    asset = ingest.load(glb)
    asset.meshes[0].points = asset.meshes[0].points.copy()
    asset.meshes[0].points[0, 0] += 0.5
    moved = tmp_path / "moved.glb"
    export.save(asset, moved)
    validate_in_order([glb, moved], opts)
    assert calls == {"nm": 5, "deg": 5, "pairs": 4}
