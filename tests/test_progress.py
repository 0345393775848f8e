"""The long stages report their progress: seams build per map and phase, measure per mesh, bake
per phase, render per pass, cage bind per mesh and cage; suture build relays them from its workers;
the bars are drawn on stderr when it is a terminal, never with --quiet or off a terminal."""

from __future__ import annotations

import os
import pty
import re
import subprocess
from pathlib import Path

from suture.pipeline.build import load_config
from suture.pipeline.build.stage import build
from suture.pipeline.cages.stage import bind_asset
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.render.stage import RenderOptions, render_to
from suture.pipeline.seams.stage import bake_asset, build_asset, measure_asset
from suture.pipeline.unwrap.stage import UnwrapOptions, unwrap_asset

from tests.build_inputs import SUTURE, make_inputs, suture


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
    table = ["sewing table: " + p for p in ("charts", "seam pairs", "texels", "seam texels", "shared triangles", "non-shared triangles")]  # fmt: skip
    assert [(i, n) for i, n, _ in built.calls] == [(0, 3)] * len(table) + [(1, 3), (2, 3)]
    assert [label.split(": ", 1)[1] for *_, label in built.calls] == [*table, "traveler's map", "sidecars"]  # fmt: skip
    measured, baked = Recorder(), Recorder()
    measure_asset(asset, progress=measured)
    reading = [(0, 5, f"torus: reading: {p}") for p in ("seams", "charts", "continuity map", "texture")]  # fmt: skip
    assert measured.calls == [*reading, (1, 5, "torus: continuity map"), (2, 5, "torus: plain bilinear"),
                              (3, 5, "torus: 2-pixel dilation"), (4, 5, "torus: seam-aware bake")]  # fmt: skip
    bake_asset(asset, tmp_path / "baked.png", progress=baked)
    assert [label for *_, label in baked.calls] == ["traveler's map", "least-squares solve", "writing"]  # fmt: skip


def test_unwrap_reports_each_mesh_and_its_field_bake_in_blocks(fixtures, tmp_path):
    asset = tmp_path / "no_uv"
    ingest_file(fixtures / "no_uv.obj", asset)
    unwrapped = Recorder()
    unwrap_asset(asset, UnwrapOptions(resolution=2048, bake_field=True), progress=unwrapped)
    (_, _, name), *field = unwrapped.calls
    assert unwrapped.calls[0][:2] == (0, 1) and field[-1] == (
        90,
        100,
        f"field bake {name}: writing",
    )
    blocks = [(i, label.split(": ")[1]) for i, n, label in field[:-1]]
    assert len(blocks) >= 2 and blocks[0] == (0, f"texels 0 of {blocks[0][1].split(' of ')[1]}")
    assert [i for i, _ in blocks] == sorted({i for i, _ in blocks}) and blocks[-1][0] < 90


def test_xatlas_runs_apart_with_a_heartbeat_and_gives_the_same_atlas(monkeypatch):
    """xatlas holds the GIL and reports nothing: a big mesh is unwrapped in a child process while
    the stage says every half second (here every 10 ms) how long it has been at it."""
    import numpy as np
    import trimesh
    from suture.pipeline.core.model import Mesh
    from suture.pipeline.unwrap import unwrap_mesh, xatlas_run

    sphere = trimesh.creation.icosphere(subdivisions=4)
    mesh = Mesh("sphere", np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int32))
    assert len(mesh.triangles) >= xatlas_run.APART
    monkeypatch.setattr(xatlas_run, "BEAT", 0.01)
    beats: list[float] = []
    apart, stats = unwrap_mesh(mesh, 256, 2, beat=beats.append)
    here, here_stats = unwrap_mesh(mesh, 256, 2)  # in this process: no beat asked for
    assert len(beats) >= 2 and beats == sorted(beats) and beats[0] >= 0.01
    assert np.array_equal(apart.values, here.values) and np.array_equal(apart.indices, here.indices)
    assert stats == here_stats and stats.charts > 1


def test_a_failing_xatlas_child_is_one_error_line():
    import numpy as np
    import pytest
    from suture.pipeline.unwrap import xatlas_run

    bad = np.array([[0, 1, 7]], dtype=np.uint32)  # a corner past the 3 points
    with pytest.raises(RuntimeError, match=r"^xatlas failed on 1 triangles \("):
        xatlas_run.generate_apart(np.zeros((3, 3)), bad, 64, 1, lambda s: None)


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


def on_a_terminal(*args, cwd: Path) -> tuple[int, str, str]:
    """``suture ARGS`` with stderr on a pseudo-terminal: (exit code, stdout, what the terminal got
    with the escape sequences taken out)."""
    master, slave = pty.openpty()
    env = {**os.environ, "COLUMNS": "120", "TERM": "xterm"}
    p = subprocess.Popen([str(SUTURE), *map(str, args)], cwd=cwd, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=slave, env=env)  # fmt: skip
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 1 << 16)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    out = p.stdout.read().decode()
    p.wait(timeout=600)
    os.close(master)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode(errors="replace"))
    return p.returncode, out, text


def last_frame(text: str, prefix: str) -> str:
    """The last line of the terminal's output starting with ``prefix`` (after its indent)."""
    lines = [line.strip() for line in re.split(r"[\r\n]+", text)]
    return [line for line in lines if line.startswith(prefix)][-1]


def test_build_draws_its_progress_on_a_terminal_and_nowhere_else(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=1)
    (root / "fixtures" / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00")
    code, out, err = on_a_terminal("build", "-j", "2", "-o", "tty", cwd=root)
    assert code == 1 and "4 assets: 3 built, 0 up to date, 1 failed" in out
    overall = last_frame(err, "assets:")
    assert (
        overall.startswith("assets: 3 done, 0 running, 1 failed")
        and " 4/4 " in overall
        and "ETA" in overall
    )
    # one bar per stage: counts of the stages that ran; broken's stages after ingest are dropped
    assert " 4/4 " in last_frame(err, "ingest") and " 3/3 " in last_frame(err, "unwrap")
    assert " 1/1 " in last_frame(err, "cage") and " 3/3 " in last_frame(err, "export:glb")
    assert "fixtures/broken failed at ingest" in err
    code, out, err = on_a_terminal("build", "-j", "2", "-o", "quiet", "--quiet", cwd=root)
    assert (
        code == 1 and "assets:" not in err and "ingest" not in err.replace("failed at ingest", "")
    )
    r = suture("build", "-j", "2", "-o", "piped", cwd=root)  # stderr a pipe: the failure lines only
    assert r.code == 1 and r.err.splitlines()[0].startswith(
        "suture: fixtures/broken failed at ingest"
    )
    assert len(r.err.splitlines()) == 2 and "assets:" not in r.err


def test_single_commands_draw_progress_on_a_terminal_only(fixtures, tmp_path):
    asset = tmp_path / "torus"
    ingest_file(fixtures / "torus.glb", asset)
    code, _, err = on_a_terminal("seams", "build", asset, "--force", cwd=tmp_path)
    assert code == 0 and "seams build: " in err and " 3/3 " in last_frame(err, "seams build")
    code, _, err = on_a_terminal("seams", "build", asset, "--force", "--quiet", cwd=tmp_path)
    assert code == 0 and err == ""
    r = suture("seams", "build", asset, "--force", cwd=tmp_path)
    assert r.code == 0 and r.err == ""


def test_build_relays_each_stage_s_own_progress_from_its_workers(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=1)
    events = []
    r = build(load_config(cwd=root, jobs=2), events.append)
    assert r.failed == () and r.ran == 19
    progress = {}
    for e in events:
        if e["event"] == "progress":
            progress.setdefault(e["stage"], set()).add(e["asset"])
    assert progress["unwrap"] == {"fixtures/no_uv"}  # the one asset without UVs
    assert progress["seams"] == {"fixtures/torus", "generated/box0"} and progress["cage"] == {"generated/box0"}  # fmt: skip
    assert progress["cluster"] == {"fixtures/torus", "fixtures/no_uv", "generated/box0"}
    starts = [(e["asset"], e["stage"]) for e in events if e["event"] == "start"]
    assert len(starts) == 19 and ("generated/box0", "cage") in starts
    assert [e["asset"] for e in events if e["event"] == "asset"] != [] and events[0][
        "event"
    ] == "plan"
