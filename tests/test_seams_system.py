"""The seam-aware bake's least-squares system (``seams.system``), prepared on a second core by
``seams bake`` and ``seams measure``: the same solution as a direct least-squares solve, the same
bits as the bake done in one thread, and the helpers it rests on."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import scipy.sparse as sp
from suture.pipeline.core.background import Background
from suture.pipeline.seams import ContinuityMap
from suture.pipeline.seams.bake import bake_solved
from suture.pipeline.seams.system import (
    LAM,
    SeamSystem,
    rows,
    sample_blocks,
    upper_csc,
    used_texels,
)

from tests.atlases import AtlasSpec, grid_atlas

WRAP = ("repeat", "repeat")


@pytest.fixture(scope="module")
def atlas():
    mesh, img = grid_atlas(AtlasSpec(charts=16, size=64))
    tex = (img / np.float32(255)).astype(np.float32)
    cmap = ContinuityMap(mesh, 64, 64, "st")
    return tex, cmap.pairs, cmap.travelers()


def test_the_system_solves_the_seams_least_squares_problem_with_chart_texels_held(atlas):
    """Against the stacked problem min |Mf x + Mk vk|² + LAM² |x - x0|² solved by dense least
    squares: the gutter texels the system returns are its solution."""
    tex, pairs, tm = atlas
    system = SeamSystem(pairs, 64, 64, WRAP, tm.inside, tex)
    used, free = system.used, system.free
    chart = tm.inside.reshape(-1)[used]
    assert len(free) > 50 and chart.any()  # gutter unknowns and held chart texels both
    blocks = sample_blocks(pairs, 64, 64, 8)
    _, column = used_texels(pairs, 64, 64, WRAP, 8, blocks)
    M = sp.vstack([
        sp.csr_matrix((d.reshape(-1), c.reshape(-1), np.arange(0, d.size + 1, 8)), shape=(len(d), len(used)))
        for c, d in (rows(pairs, 64, 64, WRAP, 8, column, e) for e in blocks)
    ]).toarray()  # fmt: skip
    rng = np.random.default_rng(3)
    start = rng.random((len(used), 3))  # any start: the chart rows are the texture's
    start[chart] = tex.reshape(-1, 3)[used[chart]]
    Mf, Mk = M[:, ~chart], M[:, chart]
    stacked = np.vstack([Mf, LAM * np.eye(len(free))])
    expected = np.linalg.lstsq(
        stacked, np.vstack([-Mk @ start[chart], LAM * start[~chart]]), rcond=None
    )[0]
    np.testing.assert_allclose(system.solve(start), expected, atol=1e-9)
    with pytest.raises(RuntimeError, match="solves once"):
        system.solve(start)  # one solve per system: its factorization is let go


def test_a_bake_with_the_system_prepared_on_another_thread_has_the_same_bits(atlas):
    tex, pairs, tm = atlas
    alone = bake_solved(tex, pairs, tm, WRAP)
    prepared = Background(SeamSystem, pairs, 64, 64, WRAP, tm.inside, tex)
    beside = bake_solved(tex, pairs, tm, WRAP, system=prepared)
    np.testing.assert_array_equal(beside, alone)
    assert (alone != tex).any()  # it did bake


@pytest.mark.parametrize("n, density, missing", [(60, 0.1, False), (300, 0.02, False), (40, 0.2, True)])  # fmt: skip
def test_the_upper_triangle_from_the_lower_one_is_the_one_scipy_makes_of_the_whole(
    n, density, missing
):
    B = sp.random(n, n, density=density, random_state=1, format="csr")
    A = (B @ B.T + sp.eye(n)).tocsr()
    if missing:  # a row with no diagonal entry
        A = A.tolil()
        A[3, 3] = 0
        A = A.tocsr()
        A.eliminate_zeros()
    d = np.random.default_rng(2).random(n)
    ref = sp.triu(A + sp.diags(d), format="csc")
    got = upper_csc(sp.tril(A, format="csr"), d)
    assert got.indices.dtype == np.int64 and got.indptr.dtype == np.int64
    np.testing.assert_array_equal(got.indptr, ref.indptr)
    np.testing.assert_array_equal(got.indices, ref.indices)
    np.testing.assert_array_equal(got.data, ref.data)


def test_a_background_call_gives_its_value_to_every_caller_and_raises_what_it_raised():
    gate = threading.Event()
    value = Background(lambda: gate.wait(5) and 42)
    gate.set()
    assert value.result() == 42 and value.result() == 42
    failed = Background(lambda: 1 / 0)
    for _ in range(2):
        with pytest.raises(ZeroDivisionError):
            failed.result()
