"""core.held: inside a build task an asset folder's model is read once and handed to the next
stage while the folder's layers hold the same bytes; a layer written, or changed in place, is read
again; outside a hold every load reads the folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, UsdGeom
from suture.pipeline import ingest
from suture.pipeline.core.held import Hold
from suture.pipeline.core.layers import write_stage_layer
from suture.pipeline.ingest.stage import ingest_file

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


@pytest.fixture
def torus(tmp_path) -> Path:
    ingest_file(FIXTURES / "torus.glb", tmp_path / "torus")
    return tmp_path / "torus"


def _tag(asset: Path, value: int) -> None:
    """A stage layer authoring a per-face primvar on the torus, as the cluster stage does."""

    def author(stage):
        mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
        faces = len(UsdGeom.Mesh(mesh).GetFaceVertexCountsAttr().Get())
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("suture:tag", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)  # fmt: skip
        pv.Set([value] * faces)

    write_stage_layer(asset, "tag.usda", author, force=True)


def test_an_unchanged_folder_is_read_once_and_each_stage_gets_its_own_copy(torus):
    hold = Hold()
    with hold.active():
        first = ingest.load(torus)
        first.meshes[0].points[:] = 0.0  # a stage changing the model it was given
        second = ingest.load(torus)
    assert (hold.reads, hold.reused) == (1, 1)
    fresh = ingest.load(torus)  # outside the hold: read from disk
    assert np.array_equal(second.meshes[0].points, fresh.meshes[0].points)
    assert not np.array_equal(second.meshes[0].points, first.meshes[0].points)
    assert second.meshes[0].triangles.tolist() == fresh.meshes[0].triangles.tolist()
    assert second.warnings == fresh.warnings


def test_a_layer_a_stage_writes_is_read_by_the_next(torus):
    hold = Hold()
    with hold.active():
        assert "tag" not in ingest.load(torus).meshes[0].attributes
        _tag(torus, 7)
        tagged = ingest.load(torus)
        again = ingest.load(torus)
    assert (hold.reads, hold.reused) == (2, 1)
    assert set(tagged.meshes[0].attributes["tag"].values.tolist()) == {7}
    assert set(again.meshes[0].attributes["tag"].values.tolist()) == {7}


def test_a_layer_changed_in_place_with_its_size_and_time_kept_is_read_again(torus):
    hold = Hold()
    _tag(torus, 1)
    layer = torus / "tag.usda"
    st = layer.stat()
    with hold.active():
        assert set(ingest.load(torus).meshes[0].attributes["tag"].values.tolist()) == {1}
        text = layer.read_text()
        assert "1, 1" in text
        layer.write_text(text.replace("1, 1", "2, 2"))  # same length
        os.utime(layer, ns=(st.st_atime_ns, st.st_mtime_ns))
        assert Sdf.Layer.Find(str(layer)) is None  # no layer kept open: the next read opens it
        values = set(ingest.load(torus).meshes[0].attributes["tag"].values.tolist())
    assert hold.reused == 0
    assert 2 in values


def test_other_read_options_and_no_hold_read_the_folder(torus):
    hold = Hold()
    with hold.active():
        ingest.load(torus)
        ingest.load(torus, ingest.ReadOptions(fps=24.0))
    assert (hold.reads, hold.reused) == (2, 0)
    other = Hold()
    ingest.load(torus)
    ingest.load(torus)
    assert (other.reads, other.reused) == (0, 0)
