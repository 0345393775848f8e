"""Resource limits: checked from headers and counts before anything is allocated, exit 3 naming
the file and the limit."""

from __future__ import annotations

import json
import re
import shutil
import struct
import subprocess
import sys
import zlib

import pytest
from suture.pipeline.core.errors import InputError, LimitExceeded
from suture.pipeline.core.limits import Limits, from_config, parse_size
from suture.pipeline.ingest.stage import ingest_file

from tests.conftest import FIXTURES


def png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` pixels (its data is one empty IDAT)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", b"") + chunk(b"IEND", b"")


@pytest.fixture(scope="module")
def asset_dir(tmp_path_factory):
    """The capsule ingested once for the module."""
    out = tmp_path_factory.mktemp("limits") / "capsule"
    ingest_file(FIXTURES / "capsule" / "capsule.gltf", out)
    return out


def real_png(width: int, height: int) -> bytes:
    """A real grey PNG of ``width`` x ``height`` zero pixels (a few hundred kB for 20000^2)."""
    z = zlib.compressobj(9)
    row = bytes(width + 1)  # filter byte 0 and the pixels
    data = b"".join(z.compress(row) for _ in range(height)) + z.flush()

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


@pytest.fixture(scope="module")
def png_20000() -> bytes:
    return real_png(20000, 20000)


@pytest.mark.parametrize(
    "bad, message",
    [
        (b"", "empty|cannot read the header"),
        (png_header(60000, 60000), "corrupt or malicious header|cannot read the header"),
        ("real", "is 20000x20000 \\(400000000 pixels\\), over the max_texture_pixels limit"),
        (b"\x89PNG\r\n\x1a\n" + b"\0" * 40, "cannot read"),
    ],
    ids=["empty", "lying-60000^2", "real-20000^2", "truncated"],
)
@pytest.mark.parametrize(
    "command",
    [
        ("seams", "build"),
        ("seams", "measure"),
        ("seams", "bake", "-o", "{tmp}/baked.png"),
        ("render", "-o", "{tmp}/r.png", "--width", "32", "--height", "32"),
    ],
    ids=["seams-build", "seams-measure", "seams-bake", "render"],
)
def test_empty_or_lying_texture_is_exit_3(
    asset_dir, png_20000, tmp_path, run, bad, message, command
):
    a = tmp_path / "a"
    shutil.copytree(asset_dir, a)
    (tex,) = (a / "textures").iterdir()
    tex.write_bytes(png_20000 if bad == "real" else bad)
    args = [c.format(tmp=tmp_path) for c in command]
    r = run(*args[:2], a, *args[2:]) if args[0] == "seams" else run(args[0], a, *args[1:])
    assert r.code == 3, r.err
    assert r.err.count("\n") == 1 and "Traceback" not in r.err
    assert re.search(message, r.err) and r.err.startswith("suture: error: ")
    assert tex.name in r.err or "texture" in r.err
    if "max_texture_pixels" in message:
        assert "raise it with --max-texture-pixels or [limits] max_texture_pixels" in r.err


def ktx2_header(width: int, height: int) -> bytes:
    """The identifier and header of a KTX2 file claiming ``width`` x ``height`` RGBA8 pixels."""
    return b"\xabKTX 20\xbb\r\n\x1a\n" + struct.pack("<9I", 37, 1, width, height, 0, 0, 1, 1, 0)


def test_ktx2_dimensions_come_from_its_header(asset_dir, tmp_path, run):
    """OpenImageIO reads no KTX2: its header still gives inspect the size and the pixel limit."""
    from suture.pipeline.core.images import image_size

    p = tmp_path / "t.ktx2"
    p.write_bytes(ktx2_header(40, 30) + bytes(64))
    assert image_size(p) == (40, 30)
    a = tmp_path / "a"
    shutil.copytree(asset_dir, a)
    (tex,) = (a / "textures").iterdir()
    tex.write_bytes(ktx2_header(20000, 20000) + bytes(64))
    r = run("seams", "build", a)
    assert r.code == 3 and r.err.count("\n") == 1
    assert "is 20000x20000 (400000000 pixels), over the max_texture_pixels limit" in r.err


GLB_2G = {
    "asset": {"version": "2.0"},
    "buffers": [{"byteLength": 25600}],
    "bufferViews": [{"buffer": 0, "byteLength": 25600}, {"buffer": 0, "byteLength": 36}],
    "accessors": [
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3",
         "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 0, "componentType": 5125, "count": 2147483647, "type": "SCALAR"},
    ],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
    "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0,
}  # fmt: skip


def glb(doc: dict, binary: bytes) -> bytes:
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(j) + 8 + len(binary)
    return (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<II", len(j), 0x4E4F534A)
        + j
        + struct.pack("<II", len(binary), 0x004E4942)
        + binary
    )


def test_2g_element_accessor_refused_before_allocating(tmp_path):
    p = tmp_path / "big_index.glb"
    p.write_bytes(glb(GLB_2G, bytes(25600)))
    # in a fresh process: the peak memory of the refusal above that of importing suture
    code = (
        "import resource, time, sys\n"
        "from suture.pipeline import ingest\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "t = time.perf_counter()\n"
        "try:\n"
        f"    ingest.load({str(p)!r})\n"
        "except Exception as e:\n"
        "    print(type(e).__name__, e)\n"
        "print(time.perf_counter() - t)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    error, seconds, extra_kib = out.stdout.strip().splitlines()
    assert error.startswith("InputError") and "accessor 1: data reads 8589934588 bytes" in error
    assert int(extra_kib) < 100 * 1024  # under 100 MB
    print(f"refused in {float(seconds) * 1000:.1f} ms, {int(extra_kib) / 1024:.1f} MiB")


@pytest.mark.parametrize("ext", [".glb", ".gltf", ".obj", ".stl", ".ply", ".off"])
def test_2gb_sparse_file_of_zeros_is_refused_from_its_head(tmp_path, run, ext):
    p = tmp_path / f"zeros{ext}"
    with open(p, "wb") as f:
        f.truncate(2 << 30)
    r = run("inspect", p)
    assert r.code == 3 and r.err.count("\n") == 1 and r.err.startswith(f"suture: error: {p}: ")


def test_triangle_limit_from_flag_and_config(tmp_path, run):
    src = FIXTURES / "torus.glb"
    r = run("inspect", src, "--max-triangles", "1000")
    assert r.code == 3 and "2304 triangles, over the max_triangles limit of 1000" in r.err
    assert "raise it with --max-triangles or [limits] max_triangles in suture.toml" in r.err
    (tmp_path / "suture.toml").write_text('[limits]\nmax_triangles = 1000\nmax_memory = "8G"\n')
    assert from_config(tmp_path) == Limits(max_triangles=1000, max_memory=8 << 30)
    assert from_config(tmp_path, max_triangles="5000").max_triangles == 5000
    (tmp_path / "suture.toml").write_text("[limits]\nmax_cats = 1\n")
    with pytest.raises(InputError, match="unknown keys max_cats"):
        from_config(tmp_path)
    assert parse_size("1.5k") == 1536 and parse_size(7) == 7
    with pytest.raises(LimitExceeded, match="over the max_memory limit of 1 KiB"):
        Limits(max_memory=1024).check_memory(4096, "an array", None)


@pytest.mark.slow
def test_5_million_obj_faces_convert_under_2gb(tmp_path):
    """The OBJ reader streams: 5 million faces (a 1583^2 vertex grid) convert to GLB within 2 GB."""
    import numpy as np

    n = 1583
    src = tmp_path / "grid.obj"
    xs, ys = np.meshgrid(np.arange(n), np.arange(n))
    i = (np.arange(n - 1)[None, :] + n * np.arange(n - 1)[:, None]).ravel() + 1
    faces = np.r_[np.c_[i, i + 1, i + n], np.c_[i + 1, i + n + 1, i + n]]
    with open(src, "w") as f:
        np.savetxt(f, np.c_[xs.ravel(), ys.ravel()], fmt="v %d %d 0")
        np.savetxt(f, faces, fmt="f %d %d %d")
    assert len(faces) == 2 * (n - 1) ** 2 > 5_000_000
    code = (  # in a fresh process, so that only this command's peak is measured
        "import resource, subprocess, sys\n"
        f"p = subprocess.run([sys.executable, '-m', 'suture.cli.main', 'convert', {str(src)!r}, "
        f"{str(tmp_path / 'grid.glb')!r}], capture_output=True, text=True)\n"
        "print(p.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, p.stderr)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rc, kib, err = out.stdout.split(" ", 2)
    assert rc == "0", err
    assert int(kib) < 2 << 20, f"peak {int(kib) >> 10} MiB"
    doc_len = struct.unpack_from("<I", (tmp_path / "grid.glb").read_bytes()[:16], 12)[0]
    doc = json.loads((tmp_path / "grid.glb").read_bytes()[20 : 20 + doc_len])
    (prim,) = doc["meshes"][0]["primitives"]
    assert doc["accessors"][prim["indices"]]["count"] == 3 * len(faces)
    print(f"peak {int(kib) >> 10} MiB")


def test_usdz_with_compressed_entries_is_refused_without_inflating(tmp_path, run):
    """USD reads only stored zip entries: a deflated one (200 MB of zeros in 200 kB) is refused,
    never inflated."""
    import zipfile

    src = tmp_path / "c.usdz"
    assert run("convert", FIXTURES / "capsule" / "capsule.gltf", src).code == 0
    names = zipfile.ZipFile(src).namelist()
    for name, deflated in (("layer", names[:1]), ("texture", names[1:])):
        bad = tmp_path / f"deflated_{name}.usdz"
        with zipfile.ZipFile(src) as z, zipfile.ZipFile(bad, "w") as out:
            for n in names:
                data = z.read(n) if n not in deflated or name == "layer" else bytes(200 << 20)
                kind = zipfile.ZIP_DEFLATED if n in deflated else zipfile.ZIP_STORED
                out.writestr(n, data, compress_type=kind)
        assert bad.stat().st_size < 1 << 20
        r = run("inspect", bad)
        assert (
            r.code == 3 and r.err.count("\n") == 1 and r.err.startswith(f"suture: error: {bad}: ")
        )
        assert "Error in '" not in r.err  # pxr's source location is left out
        if name == "texture":
            assert "compressed files are not supported" in r.err


def test_ktx2_zlib_level_is_inflated_no_further_than_its_pixels():
    """A KTX2 whose ZLIB-supercompressed level holds 256 MiB of zeros for 64x64 pixels: only the
    16 kB the pixels need are inflated; data that is not zlib is exit 3, not a zlib.error."""
    from suture.pipeline.core import ktx2

    def file(level: bytes, width: int = 64) -> bytes:
        at = 12 + 36 + 32 + 24
        return (
            ktx2_header(width, width)[:-4] + struct.pack("<I", 3)  # supercompression ZLIB
            + struct.pack("<4I2Q", 0, 0, 0, 0, 0, 0) + struct.pack("<3Q", at, len(level), 0)
            + level
        )  # fmt: skip

    bomb = zlib.compress(bytes(1 << 28), 9)
    assert len(bomb) < 1 << 20
    assert ktx2.decode(file(bomb), "bomb.ktx2").shape == (64, 64, 4)
    with pytest.raises(InputError, match="KTX2 level 0 does not inflate"):
        ktx2.decode(file(b"not zlib data"), "bad.ktx2")
