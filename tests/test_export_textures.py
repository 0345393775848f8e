"""export and convert decode every texture before copying it: a truncated PNG or JPEG, or a PNG
whose header claims more pixels than its data holds, is exit 3 with one line naming the texture's
file, and nothing is written."""

from __future__ import annotations

import json
import re
import shutil
import struct
import zlib
from pathlib import Path

import pytest

OUTPUTS = ("out.glb", "out.gltf", "out.obj", "out.usda", "out.usdz")


def _capsule(tmp_path: Path, fixtures: Path, image: str) -> Path:
    src = tmp_path / "in"
    shutil.copytree(fixtures / "capsule", src)
    doc = json.loads((src / "capsule.gltf").read_text())
    doc["images"][0]["uri"] = image
    (src / "capsule.gltf").write_text(json.dumps(doc))
    return src / "capsule.gltf"


def _jpeg(png: Path, jpg: Path) -> None:
    import OpenImageIO as oiio

    assert oiio.ImageBuf(str(png)).write(str(jpg))


def _lying_png(data: bytes, width: int, height: int) -> bytes:
    """The PNG with its IHDR claiming width x height (the chunk's CRC recomputed: it parses)."""
    assert data[12:16] == b"IHDR"
    ihdr = bytearray(data[16:29])
    struct.pack_into(">II", ihdr, 0, width, height)
    crc = struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    return data[:16] + bytes(ihdr) + crc + data[33:]


def _refused(run, out_dir: Path, args, texture: Path, problem: str) -> None:
    for name in OUTPUTS:
        r = run(*args(out_dir / name))
        assert r.code == 3, (name, r.err)
        assert re.fullmatch(re.escape(f"suture: error: {texture}: ") + problem + "\n", r.err), r.err
        assert "Traceback" not in r.err and "libpng" not in r.err
    assert list(out_dir.iterdir()) == []  # no output, no copied texture, no staging leftovers


@pytest.mark.parametrize("kind", ["truncated png", "truncated jpeg", "lying png header"])
def test_export_and_convert_refuse_a_texture_that_does_not_decode(fixtures, tmp_path, run, kind):
    png = fixtures / "capsule" / "capsule_field.png"
    image = "capsule_field.jpg" if "jpeg" in kind else "capsule_field.png"
    src = _capsule(tmp_path, fixtures, image)
    tex = src.parent / image
    if "jpeg" in kind:
        _jpeg(png, tex)
    data = tex.read_bytes()
    if kind == "lying png header":
        assert data[16:24] == struct.pack(">II", 256, 256)
        tex.write_bytes(_lying_png(data, 256, 4096))
        problem = re.escape("cannot decode texture: PNG read error: Not enough image data")
    elif kind == "truncated png":
        tex.write_bytes(data[: len(data) // 2])
        problem = "truncated PNG: chunk 'IDAT' at byte [0-9]+ runs past the end of the file"
    else:
        tex.write_bytes(data[: len(data) // 2])
        problem = "truncated JPEG: no end-of-image marker"  # libjpeg would decode it, grey
    out = tmp_path / "out"
    out.mkdir()
    _refused(run, out, lambda o: ("convert", src, o), tex, problem)
    _refused(run, out, lambda o: ("export", src, "-o", o), tex, problem)


def test_export_of_an_asset_whose_texture_was_truncated_after_ingest(fixtures, tmp_path, run):
    asset = tmp_path / "asset"
    assert run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", asset).code == 0
    tex = asset / "textures" / "capsule_field.png"
    good = run("export", asset, "-o", tmp_path / "good.gltf")
    assert good.code == 0 and (tmp_path / "capsule_field.png").read_bytes() == tex.read_bytes()
    good_bytes = tex.read_bytes()
    tex.write_bytes(good_bytes[:-600])  # the IEND chunk and the end of the pixel data
    out = tmp_path / "out"
    out.mkdir()
    _refused(
        run, out, lambda o: ("export", asset, "-o", o), tex,
        "truncated PNG: chunk 'IDAT' at byte [0-9]+ runs past the end of the file",
    )  # fmt: skip
    tex.write_bytes(good_bytes[:-12])  # only IEND cut off: the pixels decode, the file is cut
    _refused(run, out, lambda o: ("export", asset, "-o", o), tex, "truncated PNG: no IEND chunk")
