"""Multi-file outputs are swapped as a set (core.staging.write_set): a .gltf with its .bin and
images, an .obj with its .mtl and textures, a .usda with its texture folder. Killed at any point,
the main file names the old complete set or the new one, never a mix; the next run completes and
leaves nothing behind. A stage layer (cage bind) is swapped with the root layer the same way."""

from __future__ import annotations

import hashlib
import json
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import unquote

import pytest
from suture.pipeline.core.images import read_image, write_image

EXE = shutil.which("suture", path=str(Path(sys.executable).parent)) or "suture"


def _sha(path: Path) -> str:
    return (
        hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else f"MISSING {path.name}"
    )


def _gltf_set(main: Path) -> str:
    """The .gltf with each file it names replaced by that file's bytes' digest."""
    doc = json.loads(main.read_text())
    for key in ("buffers", "images"):
        for entry in doc.get(key, []):
            if "uri" in entry:
                entry["uri"] = _sha(main.parent / unquote(entry["uri"]))
    return json.dumps(doc, sort_keys=True)


def _obj_set(main: Path) -> str:
    """The .obj with its mtllib replaced by the .mtl, whose maps are replaced by their digests."""
    out = []
    for line in main.read_text().splitlines():
        if line.startswith("mtllib "):
            mtl = main.parent / line[7:]
            if not mtl.is_file():
                out.append(f"MISSING {mtl.name}")
                continue
            for m in mtl.read_text().splitlines():
                key, _, value = m.partition(" ")
                out.append(f"{key} {_sha(mtl.parent / value)}" if key.startswith("map_") else m)
        else:
            out.append(line)
    return "\n".join(out)


def _usda_set(main: Path) -> str:
    """The .usda with its texture folder's name taken out, and every file in that folder."""
    text = main.read_text()
    folders = {p.split("/")[0] for p in re.findall(r"@\./([^@/]+/[^@]+)@", text)}
    files = []
    for f in sorted(folders):
        text = text.replace(f"./{f}/", "./TEXTURES/")
        files += [f"{p.name} {_sha(p)}" for p in sorted((main.parent / f).iterdir())]
    return text + "\n".join(files)


SETS = {".gltf": _gltf_set, ".obj": _obj_set, ".usda": _usda_set}


@pytest.fixture
def two_inputs(tmp_path, fixtures) -> tuple[Path, Path]:
    """The capsule, and the capsule with its texture inverted (same names, other bytes)."""
    old, new = tmp_path / "old", tmp_path / "new"
    shutil.copytree(fixtures / "capsule", old)
    shutil.copytree(fixtures / "capsule", new)
    px = read_image(new / "capsule_field.png")
    write_image(new / "capsule_field.png", 1 - px)
    return old / "capsule.gltf", new / "capsule.gltf"


def _convert(src: Path, out: Path, *extra: str) -> None:
    r = subprocess.run([EXE, "convert", src, out, "--force", "--quiet", *extra], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr


def _references(tmp_path: Path, old: Path, new: Path, ext: str) -> tuple[str, str]:
    sets = []
    for k, src in enumerate((old, new)):
        ref = tmp_path / f"ref{k}" / f"m{ext}"
        ref.parent.mkdir()
        _convert(src, ref)
        sets.append(SETS[ext](ref))
    assert sets[0] != sets[1]
    return sets[0], sets[1]


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# Runs the command with core.staging's renames counted: at the Nth (0-based) the process ends
# with os._exit, as SIGKILL would end it (no finally block, no cleanup).
KILLER = """
import os, sys
from suture.pipeline.core import staging
n = int(sys.argv[1])
calls = [0]
real_put, real_drop = staging._put, staging._drop_swaps
def put(src, dst):
    if calls[0] == n:
        os._exit(9)
    calls[0] += 1
    real_put(src, dst)
def drop(main):
    if calls[0] == n:
        os._exit(9)
    real_drop(main)
staging._put, staging._drop_swaps = put, drop
from suture.cli.main import main
sys.argv = ["suture", *sys.argv[2:]]
main()
"""


@pytest.mark.parametrize("ext", [".gltf", ".obj", ".usda"])
def test_killed_before_every_rename_the_set_is_old_or_new(tmp_path, two_inputs, ext):
    old, new = two_inputs
    want_old, want_new = _references(tmp_path, old, new, ext)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / f"m{ext}"
    seen = []
    for n in range(20):
        _convert(old, out)
        assert SETS[ext](out) == want_old
        p = subprocess.run([sys.executable, "-c", KILLER, str(n), "convert", new, out, "--force", "--quiet"], capture_output=True, text=True)  # fmt: skip
        got = SETS[ext](out)
        assert got in (want_old, want_new), (n, got)
        seen.append("old" if got == want_old else "new")
        if p.returncode == 0:
            assert _leftovers(out_dir) == [] and got == want_new
            break
        assert p.returncode == 9, p.stderr
        _convert(new, out)  # the rerun completes and sweeps what the killed run left
        assert SETS[ext](out) == want_new and _leftovers(out_dir) == []
    else:
        pytest.fail("the run never completed")
    # the interim swap (new set under hidden names) was passed through: both states were seen,
    # the killed runs made several renames, and the completed one is byte-identical to a fresh one
    assert "old" in seen and seen.count("new") >= 2, seen
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    _convert(new, fresh / f"m{ext}")
    assert (fresh / f"m{ext}").read_bytes() == out.read_bytes()


def test_identical_sidecars_need_no_force_and_changed_ones_do(tmp_path, two_inputs, run):
    old, new = two_inputs
    out = tmp_path / "out" / "m.gltf"
    assert run("convert", old, out).code == 0
    out.unlink()  # as a run killed before its last rename leaves a first write
    r = run("convert", old, out)
    assert r.code == 0, r.err
    out.unlink()
    r = run("convert", new, out)  # capsule_field.png would change: refused, nothing touched
    assert r.code == 2 and r.err == f"suture: error: {out.parent / 'capsule_field.png'}: already exists (use --force to replace it)\n"  # fmt: skip
    assert sorted(p.name for p in out.parent.iterdir()) == ["capsule_field.png", "m.bin"]


@pytest.mark.parametrize("ext", [".gltf", ".obj"])
def test_concurrent_force_writers_of_one_set_take_turns(tmp_path, two_inputs, ext):
    old, new = two_inputs
    want = _references(tmp_path, old, new, ext)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / f"m{ext}"
    for _ in range(3):
        procs = [
            subprocess.Popen([EXE, "convert", src, out, "--force", "--quiet"], stderr=subprocess.PIPE)
            for src in (old, new, old, new)
        ]  # fmt: skip
        assert [p.wait(timeout=300) for p in procs] == [0] * 4, [p.stderr.read() for p in procs]
        assert SETS[ext](out) in want and _leftovers(out_dir) == []


def _kill_randomly(tmp_path: Path, args: list, tries: int, check, seed: int) -> None:
    """``tries`` SIGKILLs at random points of ``suture ARGS`` (from 30% of its duration on, where
    the output is written); ``check()`` after each."""
    rng = random.Random(seed)
    t = time.monotonic()
    assert subprocess.run([EXE, *map(str, args)], capture_output=True).returncode == 0
    duration = time.monotonic() - t
    for _ in range(tries):
        p = subprocess.Popen([EXE, *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        time.sleep(rng.uniform(0.3, 1.1) * duration)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
        check()
    assert subprocess.run([EXE, *map(str, args)], capture_output=True).returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("ext", [".gltf", ".obj"])
def test_sigkill_during_convert_leaves_the_old_set_or_the_new(tmp_path, two_inputs, ext):
    old, new = two_inputs
    want_old, want_new = _references(tmp_path, old, new, ext)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / f"m{ext}"
    _convert(old, out)
    _kill_randomly(
        tmp_path, ["convert", new, out, "--force", "--quiet"], 12,
        lambda: (SETS[ext](out) in (want_old, want_new)) or pytest.fail(SETS[ext](out)),
        seed=19,
    )  # fmt: skip
    assert SETS[ext](out) == want_new and _leftovers(out_dir) == []


@pytest.mark.slow
def test_sigkill_during_cage_bind_leaves_the_old_binding_or_the_new(tmp_path):
    """Rebinding with --force to other coordinates: after each kill the asset composes the old
    cage.usdc or the new one (byte for byte), validates, and a rerun completes."""
    from tests.test_cages_stage import setup

    asset = setup(tmp_path)[0]
    bind = ["cage", "bind", asset, "--force", "--quiet", "--cages", tmp_path / "rig.usda"]
    layers = {}
    for coords in ("gc", "mvc", "gc"):
        assert subprocess.run([EXE, *map(str, bind), "--coords", coords]).returncode == 0
        layers[coords] = (asset / "cage.usdc").read_bytes()
    assert layers["gc"] != layers["mvc"]

    def check() -> None:
        assert (asset / "cage.usdc").read_bytes() in layers.values()
        assert "./cage.usdc" in (asset / "asset.usda").read_text()
        r = subprocess.run([EXE, "validate", asset], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr

    _kill_randomly(tmp_path, [*bind, "--coords", "mvc"], 12, check, seed=7)
    assert (asset / "cage.usdc").read_bytes() == layers["mvc"]
    assert _leftovers(asset) == [] and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # fmt: skip


def test_a_stage_layer_a_killed_run_left_unreferenced_is_replaced_without_force(tmp_path, run):
    """cage.usdc is written before the root layer names it: a run killed in between leaves it
    unreferenced (the asset as before); the next bind, without --force, replaces it."""
    from tests.test_cages_stage import setup

    asset = setup(tmp_path)[0]
    (asset / "cage.usdc").write_bytes(b"left by a killed run")
    r = run("cage", "bind", asset, "--cages", tmp_path / "rig.usda")
    assert r.code == 0, r.err
    assert "./cage.usdc" in (asset / "asset.usda").read_text()
    r = run("cage", "bind", asset, "--cages", tmp_path / "rig.usda")  # now it is the asset's
    assert r.code == 2 and r.err == f"suture: error: {asset / 'cage.usdc'}: already exists (use --force to replace it)\n"  # fmt: skip
