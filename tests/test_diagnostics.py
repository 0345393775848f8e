"""pxr's diagnostics captured into suture warnings, never printed raw to stderr."""

from __future__ import annotations

import pytest
from pxr import Usd
from suture.pipeline import ingest
from suture.pipeline.core.diagnostics import captured
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.usd_read import open_stage

BROKEN = (
    '#usda 1.0\n(\n defaultPrim = "A"\n subLayers = [@./nope.usda@]\n)\n'
    'def Xform "A" (references = @./gone.usda@) {\n def Mesh "M" {\n'
    "  point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n  int[] faceVertexCounts = [3]\n"
    "  int[] faceVertexIndices = [0,1,2]\n }\n}\n"
)


def _broken(tmp_path):
    p = tmp_path / "broken.usda"
    p.write_text(BROKEN)
    return p


def test_captured_collects_cleaned_messages_and_prints_nothing(tmp_path, capfd):
    p = _broken(tmp_path)
    with captured() as found:
        Usd.Stage.Open(str(p))
        Usd.Stage.Open(str(p))  # the same warnings again: kept once
    assert capfd.readouterr().err == ""
    assert [d.kind for d in found] == ["TF_DIAGNOSTIC_WARNING_TYPE"] * 2
    assert {d.source for d in found} == {"UsdStage::_ReportErrors"}
    assert "Could not load sublayer" in found[0].message and "nope.usda" in found[0].message
    assert "gone.usda" in found[1].message
    assert all("0x" not in d.message and "pxrInternal" not in d.source for d in found)


def test_open_stage_and_load_turn_them_into_warnings(tmp_path, capfd):
    p = _broken(tmp_path)
    with pytest.raises(InputError, match="missing layer"):  # by default a missing layer is an error
        open_stage(p, [])
    posted = []
    assert open_stage(p, posted, ingest.ReadOptions(allow_missing=True))
    assert len(posted) == 2
    asset = ingest.load(p, ingest.ReadOptions(allow_missing=True))
    assert capfd.readouterr().err == ""
    usd = [w for w in asset.warnings if w.startswith("USD: ")]
    assert len(usd) == 2 and "nope.usda" in usd[0]


def test_cli_shows_them_as_suture_warnings(tmp_path, run_process):
    r = run_process("ingest", _broken(tmp_path), "-o", tmp_path / "out", "--allow-missing")
    assert r.code == 0, r.err
    lines = r.err.splitlines()
    assert "Warning: in" not in r.err
    usd = [ln for ln in lines if ln.startswith("suture: warning:") and ": USD: " in ln]
    assert len(usd) == 2 and "nope.usda" in usd[0] and "gone.usda" in usd[1]
