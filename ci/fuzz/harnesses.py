"""One fuzz target per reader: each takes the bytes of an input and reads them the way a command
does. A target may raise suture's own errors (bad input, refused cleanly); anything else, a hang
or a crash is a bug. Shared by the atheris runner (``ci/fuzz/run``) and the replay test."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
CORPUS = ROOT.parent / "shared" / "corpus"
FOUND = FIXTURES / "malformed" / "fuzz"  # regression files: inputs the fuzzer once broke suture on
_OBJ_WITH_MTL = (
    b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n"
)


class Target:
    """A reader under fuzzing: ``run(data)`` reads ``data``; ``seeds`` are real inputs."""

    def __init__(self, name: str, run: Callable[[bytes], None], seeds: Callable[[], list[Path]]):
        self.name, self.run, self.seeds = name, run, seeds


_work = Path(tempfile.mkdtemp(prefix="suture-fuzz-"))


def _file(name: str, data: bytes) -> Path:
    p = _work / name
    p.write_bytes(data)
    return p


def _load(ext: str) -> Callable[[bytes], None]:
    def run(data: bytes) -> None:
        from suture.pipeline import ingest
        from suture.pipeline.core.errors import SutureError

        try:
            ingest.load(_file(f"in{ext}", data))
        except SutureError:
            pass

    return run


def _mtl(data: bytes) -> None:
    from suture.pipeline import ingest
    from suture.pipeline.core.errors import SutureError

    _file("m.mtl", data)
    try:
        ingest.load(_file("in.obj", _OBJ_WITH_MTL))
    except SutureError:
        pass


def _texture(data: bytes) -> None:
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.core.images import read_image

    try:
        read_image(_file("t.png", data))
    except SutureError:
        pass


def _rig(data: bytes) -> None:
    from suture.pipeline.cages.rig import Rig
    from suture.pipeline.core.errors import SutureError

    try:
        Rig.load(_file("rig.obj", data))
    except SutureError:
        pass


_sidecar_table: Path | None = None


def _sidecar_asset() -> Path:
    """A capsule with its continuity map built, once per process; returns its table file."""
    global _sidecar_table
    if _sidecar_table is None:
        from suture.pipeline.ingest.stage import ingest_file
        from suture.pipeline.seams.stage import build_asset

        folder = _work / "capsule"
        ingest_file(FIXTURES / "capsule" / "capsule.gltf", folder)
        build_asset(folder)
        (_sidecar_table,) = (folder / "textures").glob("*.table.json")
        _sidecar_table.with_suffix(".seed").write_bytes(_sidecar_table.read_bytes())
    return _sidecar_table


def _sidecar(data: bytes) -> None:
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.seams.sidecar import read_sidecars

    table = _sidecar_asset()
    table.write_bytes(data)
    try:
        read_sidecars(table)
    except SutureError:
        pass


def _glob(*patterns: str) -> Callable[[], list[Path]]:
    def seeds() -> list[Path]:
        out = []
        bases = [Path(__file__).parent / "seeds", FIXTURES]
        if not os.environ.get("SUTURE_FUZZ_REPO_SEEDS"):  # set by reproducible runs
            bases.append(CORPUS)
        for base in bases:
            for pat in patterns:
                out += sorted(
                    p for p in base.rglob(pat) if p.is_file() and p.stat().st_size < 1 << 20
                )
        return out[:200]

    return seeds


def _sidecar_seeds() -> list[Path]:
    return [_sidecar_asset().with_suffix(".seed")]


TARGETS = {
    t.name: t
    for t in (
        Target("gltf", _load(".gltf"), _glob("*.gltf")),
        Target("glb", _load(".glb"), _glob("*.glb")),
        Target("obj", _load(".obj"), _glob("*.obj")),
        Target("mtl", _mtl, _glob("*.mtl")),
        Target("ply", _load(".ply"), _glob("*.ply")),
        Target("stl", _load(".stl"), _glob("*.stl")),
        Target("off", _load(".off"), _glob("*.off")),
        Target("usda", _load(".usda"), _glob("*.usda")),
        Target("texture", _texture, _glob("*.png")),
        Target("rig", _rig, _glob("*.obj")),
        Target("sidecar", _sidecar, _sidecar_seeds),
    )
}


def found_inputs() -> list[tuple[str, Path]]:
    """(target, file) of every regression file under fixtures/malformed/fuzz/TARGET/."""
    if not FOUND.is_dir():
        return []
    return [
        (d.name, f)
        for d in sorted(FOUND.iterdir())
        if d.name in TARGETS
        for f in sorted(d.iterdir())
    ]
