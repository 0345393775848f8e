"""The long stages report their progress: seams build per map and phase, measure per mesh, bake
per phase, render per pass, cage bind per mesh and cage."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.cages.stage import bind_asset
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.render.stage import RenderOptions, render_to
from suture.pipeline.seams.stage import bake_asset, build_asset, measure_asset

from tests.build_inputs import make_inputs


class Recorder:
    def __init__(self) -> None:
        self.calls: list[tuple[int, int, str]] = []

    def __call__(self, i: int, n: int, label: str = "") -> None:
        self.calls.append((i, n, label))


def test_seams_stages_report_each_phase(fixtures, tmp_path):
    asset = tmp_path / "torus"
    ingest_file(fixtures / "torus.glb", asset)
    built = Recorder()
    build_asset(asset, progress=built)
    assert [(i, n) for i, n, _ in built.calls] == [(0, 3), (1, 3), (2, 3)]
    assert [label.rsplit(": ", 1)[1] for *_, label in built.calls] == ["sewing table", "traveler's map", "sidecars"]  # fmt: skip
    measured, baked = Recorder(), Recorder()
    measure_asset(asset, progress=measured)
    assert [(i, n) for i, n, _ in measured.calls] == [(0, 1)]
    bake_asset(asset, tmp_path / "baked.png", progress=baked)
    assert [label for *_, label in baked.calls] == ["traveler's map", "least-squares solve", "writing"]  # fmt: skip


def test_render_reports_each_pass_and_cage_bind_each_cage(fixtures, tmp_path):
    asset = tmp_path / "torus"
    ingest_file(fixtures / "torus.glb", asset)
    rendered = Recorder()
    opts = RenderOptions(
        width=33, height=33, mode="irender", passes=3, shadow_samples=1, ao_samples=1
    )
    render_to(asset, tmp_path / "shot.png", opts, progress=rendered)
    assert [(i, n, label) for i, n, label in rendered.calls] == [(0, 3, "pass 1"), (1, 3, "pass 2"), (2, 3, "pass 3")]  # fmt: skip
    root = make_inputs(tmp_path / "rig", fixtures=(), boxes=1)
    box = tmp_path / "box"
    ingest_file(root / "generated" / "box0.obj", box)
    bound = Recorder()
    bind_asset(box, Path(root / "rig.usda"), progress=bound)
    assert bound.calls == [(0, 1, "box0: cage cage")]
