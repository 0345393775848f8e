"""Kill-safe outputs: a killed writer leaves the previous complete output or the new one, its
leftovers are swept by the next run, concurrent --force writers take turns."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from suture.pipeline.core.staging import staged_dir, sweep

EXE = shutil.which("suture", path=str(Path(sys.executable).parent)) or "suture"


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen(
        [EXE, *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _timed(*args) -> float:
    t = time.monotonic()
    p = _start(*args)
    assert p.wait(timeout=300) == 0, p.stderr.read().decode()
    return time.monotonic() - t


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


def _check_whole(folder: Path, run) -> None:
    r = run("validate", folder)
    assert r.code == 0, r.out + r.err
    r = run("inspect", folder, "--json")
    assert r.code == 0 and json.loads(r.out)["triangles"] > 0


def test_staged_dir_swaps_and_sweeps(tmp_path):
    target = tmp_path / "out"
    with staged_dir(target) as tmp:
        (tmp / "a").write_text("old")
    stale = tmp_path / ".out.999999999.stage-x"  # a process id that cannot be alive
    stale.mkdir()
    (tmp_path / ".out.999999999.stage-y.json").write_text("{}")
    mine = tmp_path / f".out.{os.getpid()}.stage-z"
    mine.mkdir()
    with staged_dir(target, force=True) as tmp:
        assert not stale.exists() and mine.exists()  # swept before staging; a live one is kept
        (tmp / "b").write_text("new")
        assert (target / "a").read_text() == "old"  # the old one stays whole until the swap
    assert sorted(p.name for p in target.iterdir()) == ["b"]
    mine.rmdir()
    assert sweep(target) == 0 and _leftovers(target) == []


def test_output_whose_parent_is_a_file_is_one_line(tmp_path, run, fixtures):
    (tmp_path / "file").write_text("x")
    for args in (
        ("ingest", fixtures / "torus.glb", "-o", tmp_path / "file" / "asset"),
        ("convert", fixtures / "torus.glb", tmp_path / "file" / "x.glb"),
    ):
        r = run(*args)
        assert r.code == 2 and r.err.count("\n") == 1 and "Traceback" not in r.err
        assert (
            r.err
            == f"suture: error: {args[-1]}: cannot write the output here ({tmp_path / 'file'} is a file)\n"
        )
        assert "stage-" not in r.err


@pytest.mark.slow
def test_sigkill_during_ingest_and_seams_build_leaves_a_whole_asset(tmp_path, fixtures, run):
    """20 SIGKILLs at random points; after each the asset validates, and the next run completes."""
    rng = random.Random(19)
    src = fixtures / "capsule" / "capsule.gltf"
    a = tmp_path / "asset"
    ingest = ("ingest", src, "-o", a, "--force", "--quiet")
    build = ("seams", "build", a, "--force", "--quiet")
    t_ingest = _timed(*ingest)
    t_build = _timed(*build)
    for args, duration in [(ingest, t_ingest)] * 10 + [(build, t_build)] * 10:
        if args is build and not (a / "seams.usda").exists():
            assert _timed(*build) > 0
        p = _start(*args)
        time.sleep(rng.uniform(0.2, 1.0) * duration)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
        _check_whole(a, run)
    assert _timed(*ingest) > 0 and _timed(*build) > 0  # reruns complete
    assert _leftovers(a) == []
    assert not [p for p in (a / "textures").iterdir() if ".stage-" in p.name]


@pytest.mark.parametrize("writers", [2])
def test_concurrent_force_writers_take_turns(tmp_path, fixtures, run, writers):
    a = tmp_path / "asset"
    procs = [
        _start("ingest", fixtures / "capsule" / "capsule.gltf", "-o", a, "--force", "--quiet")
        for _ in range(writers)
    ]
    assert [p.wait(timeout=300) for p in procs] == [0] * writers
    _check_whole(a, run)
    assert _leftovers(a) == []


def test_output_on_a_read_only_file_system_is_one_line(tmp_path, run, fixtures):
    """Needs a read-only mount: root may make one (a container may refuse: then it skips)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)],
                           capture_output=True)  # fmt: skip
    if mount.returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        for args in (
            ("ingest", fixtures / "torus.glb", "-o", ro / "asset"),
            ("convert", fixtures / "torus.glb", ro / "x.glb"),
            ("export", fixtures / "torus.glb", "-o", ro / "sub" / "x.usdz"),
        ):
            r = run(*args)
            assert r.code == 2, r.err
            assert (
                r.err
                == f"suture: error: {args[-1]}: cannot write the output here (Read-only file system)\n"
            )
    finally:
        subprocess.run(["umount", str(ro)], check=True)
