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
if not CORPUS.is_dir():  # as the tests find it (tests/conftest.py)
    CORPUS = Path(os.environ.get("SUTURE_CORPUS", "/nonexistent"))
FOUND = FIXTURES / "malformed" / "fuzz"  # regression files: inputs the fuzzer once broke suture on
_OBJ_WITH_MTL = (
    b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n"
)


class Target:
    """A reader under fuzzing: ``run(data)`` reads ``data``; ``seeds`` are real inputs;
    ``mutator(data, max_size, seed)``: libFuzzer's custom mutator, where byte changes seldom reach
    what the target is for."""

    def __init__(
        self,
        name: str,
        run: Callable[[bytes], None],
        seeds: Callable[[], list[Path]],
        mutator: Callable[[bytes, int, int], bytes] | None = None,
    ):
        self.name, self.run, self.seeds, self.mutator = name, run, seeds, mutator


# values of every JSON type a property may be swapped for (``_json_mutator``)
_SWAPS = (
    lambda r, v: "x",
    lambda r, v: r.choice((-1, 0, 1, 3, 255, 1 << 31, 1 << 62)),
    lambda r, v: r.choice((0.5, -0.0, 1e308, -1e-300)),
    lambda r, v: r.choice((True, False)),
    lambda r, v: None,
    lambda r, v: [],
    lambda r, v: [v],
    lambda r, v: {},
    lambda r, v: {"a": v},
    lambda r, v: [r.randrange(-2, 8) for _ in range(r.randrange(1, 5))],
)


def _json_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """A glTF document with one value (object member or array item, picked by ``seed``) swapped
    for one of another JSON type, removed, or its container emptied: the type confusions a
    byte-flip almost never makes while keeping the JSON whole. Anything else, and one time in
    five, gets libFuzzer's byte mutation."""
    import json
    import random

    import atheris

    rng = random.Random(seed)
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError, RecursionError):
        doc = None
    if not isinstance(doc, dict) or rng.random() < 0.2:
        return atheris.Mutate(data, max_size)
    out = json.dumps(_swapped(doc, rng)).encode()
    return out if len(out) <= max_size else data


def _glb_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """``_json_mutator`` on a GLB's JSON chunk, the container rebuilt around it (its BIN chunk
    kept as it is); anything but a GLB gets libFuzzer's byte mutation."""
    import json
    import random
    import struct

    import atheris

    rng = random.Random(seed)
    doc = None
    if len(data) >= 20 and data[:4] == b"glTF" and rng.random() >= 0.2:
        (n,) = struct.unpack_from("<I", data, 12)
        try:
            doc = json.loads(data[20 : 20 + n])
        except (ValueError, UnicodeDecodeError, RecursionError):
            doc = None
    if not isinstance(doc, dict):
        return atheris.Mutate(data, max_size)
    text = json.dumps(_swapped(doc, rng)).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + data[20 + n :]
    out = struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body
    return out if len(out) <= max_size else data


def _swapped(doc: dict, rng) -> dict:
    """``doc`` with one value swapped, removed or emptied (see ``_json_mutator``)."""
    slots, todo = [], [doc]
    while todo and len(slots) < 20000:
        c = todo.pop()
        for k in c if isinstance(c, dict) else range(len(c)):
            slots.append((c, k))
            if isinstance(c[k], dict | list):
                todo.append(c[k])
    if not slots:
        return doc
    c, k = rng.choice(slots)
    how = rng.random()
    if how < 0.1:
        del c[k]
    elif how < 0.15 and isinstance(c[k], dict | list):
        c[k].clear()
    else:
        c[k] = rng.choice(_SWAPS)(rng, c[k])
    return doc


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
    """An MTL beside an OBJ; the textures suture packs of its maps (map_Pr, map_Pm, map_d of
    ``t.png``, a 2x2 PNG there) are made too."""
    import numpy as np
    from suture.pipeline import ingest
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.core.png import write_png

    _file("m.mtl", data)
    if not (_work / "t.png").exists():
        _file("t.png", write_png(np.arange(16, dtype=np.uint8).reshape(2, 2, 4) * 16))
    try:
        asset = ingest.load(_file("in.obj", _OBJ_WITH_MTL))
        for tex in asset.textures:
            if tex.make is not None:
                assert tex.data.startswith(b"\x89PNG")
    except SutureError:
        pass


def _texture(data: bytes) -> None:
    """Texture decoding: export's whole check (PNG chunks, JPEG markers, the 8-bit decode), then
    the float decode the stages read. A PNG that ``png.decodes`` vouches for (export then skips
    its decode) must decode through OpenImageIO: anything else is a finding."""
    from suture.pipeline.core import png
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.core.images import read_image, verify_texture
    from suture.pipeline.core.model import Texture

    path = _file("t.png", data)
    try:
        verify_texture(Texture(path=path, name=path.name))
    except SutureError:
        pass
    try:
        read_image(path)
    except SutureError:
        if png.decodes(data):
            raise AssertionError(
                "png.decodes vouched for a PNG OpenImageIO does not decode"
            ) from None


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


def _validate(data: bytes) -> None:
    """validate on a USD file: its own readers of meshes, materials and layers (the Khronos
    validator and the renders are left out: they are other programs and other targets)."""
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.validate.stage import ValidateOptions, validate_asset

    try:
        validate_asset(_file("v.usda", data), ValidateOptions(ignore=("gltf",)))
    except SutureError:
        pass


def _config(data: bytes) -> None:
    """suture.toml as each of its readers takes it: [build], [validate] and [limits]."""
    from suture.pipeline.build.config import load_config, make_options
    from suture.pipeline.build.stage import STAGES
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.core.limits import from_config
    from suture.pipeline.validate.config import read_config

    folder = _work / "config"
    folder.mkdir(exist_ok=True)
    path = folder / "suture.toml"
    path.write_bytes(data)

    def build_options() -> None:  # and each stage's options, as a build makes them
        config = load_config(path)
        for table in (config.options, *(o.options for o in config.overrides)):
            for name, given in table.items():
                stage = STAGES.get(name)
                cls = stage.options_type() if stage is not None else None
                if cls is not None:
                    files = set(stage.file_options)
                    given = {k: v for k, v in given.items() if k not in files}
                    make_options(cls, given, name, stage.hidden)

    for read in (build_options, lambda: read_config(path), lambda: from_config(folder)):
        try:
            read()
        except SutureError:
            pass


def _ktx2(data: bytes) -> None:
    """A KTX2 texture (glTF's KHR_texture_basisu carries them as files): the header read for
    inspect's resolutions and the decode of the texture stages."""
    from suture.pipeline.core import ktx2
    from suture.pipeline.core.errors import SutureError
    from suture.pipeline.core.images import image_size, read_image

    path = _file("t.ktx2", data)
    image_size(path)
    for read in (lambda: read_image(path), lambda: ktx2.decode(data, path)):
        try:
            read()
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


def _compressed(kind: str, *patterns: str) -> Callable[[], list[Path]]:
    """GLBs whose geometry is ``kind`` compressed: the corpus' and the fixtures written so."""

    def seeds() -> list[Path]:
        from suture.pipeline import export, ingest

        out = _work / f"seeds-{kind}"
        out.mkdir(exist_ok=True)
        for src in (FIXTURES / "torus.glb", FIXTURES / "two_meshes.gltf"):
            dst = out / f"{src.stem}.glb"
            if not dst.exists():
                export.save(ingest.load(src), dst, export.WriteOptions(compress=kind))
        return sorted(out.glob("*.glb")) + _glob(*patterns)()

    return seeds


def _corpus_seeds() -> bool:
    """Whether seeds come from the corpus too (not in reproducible runs: ci/fuzz/run --runs)."""
    return CORPUS.is_dir() and not os.environ.get("SUTURE_FUZZ_REPO_SEEDS")


def _skel_seeds() -> list[Path]:
    """UsdSkel layers: the seed written by hand and the corpus' skinned and morphed glTFs as USD."""
    from suture.pipeline import export, ingest

    out = _work / "seeds-skel"
    out.mkdir(exist_ok=True)
    for name in ("simple_skin.gltf", "AnimatedMorphCube.glb", "SimpleMorph.gltf"):
        for src in sorted(CORPUS.rglob(name))[:1] if _corpus_seeds() else []:
            dst = out / f"{src.stem}.usda"
            if not dst.exists():
                export.save(ingest.load(src), dst)
    return [Path(__file__).parent / "seeds" / "skin.usda", *sorted(out.glob("*.usda"))]


def _ktx2_seeds() -> list[Path]:
    """The corpus' KTX2 files, and a 2x2 RGBA8 one written here (the corpus may be absent)."""
    import struct

    p = _work / "seed.ktx2"
    if not p.exists():
        ident = b"\xabKTX 20\xbb\r\n\x1a\n"
        pixels = bytes(range(16))
        dfd = struct.pack("<I", 4)  # an empty data format descriptor block list
        header = struct.pack("<9I", 37, 1, 2, 2, 0, 0, 1, 1, 0)  # VK_FORMAT_R8G8B8A8_UNORM
        at = 12 + 36 + 32 + 24  # identifier, header, index, one level's entry: the DFD follows
        index = struct.pack("<4I2Q", at, len(dfd), 0, 0, 0, 0)
        level = struct.pack("<3Q", at + len(dfd), len(pixels), len(pixels))
        p.write_bytes(ident + header + index + level + dfd + pixels)
    return [p, *_glob("*.ktx2")()]


TARGETS = {
    t.name: t
    for t in (
        Target("gltf", _load(".gltf"), _glob("*.gltf")),
        Target("gltf-json", _load(".gltf"), _glob("*.gltf"), _json_mutator),
        Target("glb-json", _load(".glb"), _glob("*.glb"), _glb_mutator),
        Target("glb", _load(".glb"), _glob("*.glb")),
        Target("obj", _load(".obj"), _glob("*.obj")),
        Target("mtl", _mtl, _glob("*.mtl")),
        Target("ply", _load(".ply"), _glob("*.ply")),
        Target("stl", _load(".stl"), _glob("*.stl")),
        Target("off", _load(".off"), _glob("*.off")),
        Target("usda", _load(".usda"), _glob("*.usda")),
        Target("texture", _texture, _glob("*.png", "*.jpg")),
        Target("rig", _rig, _glob("*.obj")),
        Target("sidecar", _sidecar, _sidecar_seeds),
        Target("draco", _load(".glb"), _compressed("draco", "*Draco*.glb", "*draco*.glb")),
        Target("meshopt", _load(".glb"), _compressed("meshopt", "*Meshopt*.glb")),
        Target("skel", _load(".usda"), _skel_seeds),
        Target("ktx2", _ktx2, _ktx2_seeds),
        Target("validate", _validate, _glob("*.usda")),
        Target("config", _config, _glob("suture.toml")),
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
