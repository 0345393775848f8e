"""Inputs of the build tests: the fixtures, generated textured boxes with a cage rig, and the
suture.toml that builds them."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from suture.pipeline import export
from suture.pipeline.cages.shapes import box_cage
from suture.pipeline.core.model import Asset, Mesh

from tests.conftest import FIXTURES, Result

sys.path.insert(0, str(FIXTURES))
from boxes import write_box  # noqa: E402 - fixtures/boxes.py

FIXTURE_FILES = ("torus.glb", "capsule", "two_meshes.gltf", "two_meshes.bin", "no_uv.obj",
                 "cube.stl", "cube.off", "quad.ply", "strips.ply", "demo/scene.glb")  # fmt: skip
STAGES = ["ingest", "unwrap", "seams", "cluster", "validate", "export:glb"]
BOX_STAGES = ["ingest", "unwrap", "seams", "cluster", "cage", "validate", "export:glb"]
CLUSTER = {"channels": ["orientation", "stretch"], "thresholds": [0.3, 0.1]}

TOML = f"""
[build]
inputs = ["fixtures/**/*.{{glb,gltf,obj,stl,off,ply}}", "generated/*.obj"]
output = "out"
stages = {STAGES}

[build.options.unwrap]
resolution = 256

[build.options.cluster]
channels = {CLUSTER["channels"]}
thresholds = {CLUSTER["thresholds"]}

[[build.override]]
glob = "generated/*"
stages = {BOX_STAGES}
[build.override.options.cage]
cages = "rig.usda"
"""


def make_inputs(root: Path, fixtures: tuple[str, ...] = FIXTURE_FILES, boxes: int = 10) -> Path:
    """``root`` with fixtures/, generated/ (``boxes`` boxes), rig.usda and suture.toml."""
    for name in fixtures:
        src, dst = FIXTURES / name, root / "fixtures" / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copyfile(src, dst)
    for i in range(boxes):
        write_box(root / "generated", f"box{i}", i, size=0.8 + 0.05 * (i % 10))  # inside the rig
    lo, hi = (-0.9, -0.9, -0.9), (0.9, 0.9, 0.9)
    points, faces = box_cage(lo, hi)
    rig = Asset(name="rig", meshes=[Mesh("cage", points, faces)])
    export.save(rig, root / "rig.usda", export.WriteOptions(force=True))
    (root / "suture.toml").write_text(TOML)
    return root


def tree_digest(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """{relative path: sha256} of every file under ``folder`` (hidden folders and ``skip`` out)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and not any(part.startswith(".") for part in rel.split("/")):
            if not rel.startswith(skip):
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


SUTURE = Path(sys.executable).parent / "suture"


def suture(*args, cwd: Path, timeout: float = 600) -> Result:
    """The installed ``suture`` command run in ``cwd``."""
    p = subprocess.run([str(SUTURE), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                       timeout=timeout)  # fmt: skip
    return Result(p.returncode, p.stdout, p.stderr)


def left_running(root: Path, *args: str, tmp: Path | None = None) -> list[str]:
    """``suture build ARGS`` run in ``root`` in a session of its own (``tmp``: its TMPDIR), its
    output to a file; once it has exited, the processes of that session still running (not
    zombies, nor exiting), as "PID COMMAND";
    left out are those that end by themselves a moment after the processes they serve:
    multiprocessing's resource tracker (once the last process holding its pipe has ended) and the
    workers' Khronos validators (node, once its worker's end closed its input)."""
    with open(root / "build-output.txt", "w") as out:
        env = {**os.environ, "TMPDIR": str(tmp)} if tmp is not None else None
        p = subprocess.Popen([str(SUTURE), "build", *args], cwd=root, stdout=out, stderr=out,
                             start_new_session=True, env=env)  # fmt: skip
        assert p.wait(timeout=600) in (0, 1), (root / "build-output.txt").read_text()[-2000:]
    running = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # ended meanwhile
            continue
        name, fields = text[text.index("(") + 1 : text.rindex(")")], text[text.rindex(")") + 2 :].split()  # fmt: skip
        if int(fields[3]) == p.pid and fields[0] != "Z":
            try:
                command = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            # an empty command line: the process is in its exit, its memory already released (a
            # worker's last moment, reparented to init, on a loaded machine): it runs no more code
            if command and "multiprocessing.resource_tracker" not in command and name != "node":
                running.append(f"{stat.parent.name} {name}")
    return running
