"""KTX2 textures (KHR_texture_basisu) through glTF -> USD -> glTF and USD -> glTF -> USD.

The corpus' KTX2 files (Basis ETC1S, UASTC, an uncompressed RGBA8) are put on the Khronos textured
box. USD gets a PNG (UsdUVTexture cannot read KTX2) whose pixels equal what three.js's copy of the
Basis Universal transcoder decodes; the KTX2 itself is kept beside it and written back, byte for
byte, as the extension's image on glTF export."""

from __future__ import annotations

import base64
import json
import os
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.core import ktx2
from suture.pipeline.core.images import read_image
from suture.pipeline.export import WriteOptions
from suture.pipeline.export.stage import ExportOptions, export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import khronos, node_json, three_available

BOX = "assimp/test/models/glTF2/BoxTextured-glTF"
KTX = "gltf-transform"
BASIS = ["2d_etc1s", "2d_uastc", "test"]


def _three_decode(path: Path) -> np.ndarray:
    """RGBA8 of a Basis KTX2 by three.js's Basis Universal transcoder (wasm, in node)."""
    if not three_available():
        if os.environ.get("CI"):
            raise AssertionError("three (npm) is missing in CI; ci/setup installs it")
        pytest.skip("three (npm) is not installed; ci/setup installs it")
    out = node_json("ktx2_decode.mjs", str(path))
    rgba = np.frombuffer(base64.b64decode(out["rgba"]), np.uint8)
    return rgba.reshape(out["height"], out["width"], 4)


def _box(corpus: Path, tmp: Path, name: str, fallback: bool = False, glb: bool = False) -> Path:
    """The textured box with ``name``.ktx2 as its KHR_texture_basisu image (and its PNG as the
    core ``source`` with ``fallback``); a .gltf beside its files, or a GLB holding them."""
    tmp.mkdir(parents=True, exist_ok=True)
    doc = json.loads((corpus / BOX / "BoxTextured.gltf").read_text())
    data = (corpus / KTX / f"{name}.ktx2").read_bytes()
    tex = {"sampler": 0, "extensions": {"KHR_texture_basisu": {"source": 0}}}
    doc["images"] = [{"uri": f"{name}.ktx2", "mimeType": "image/ktx2"}]
    doc["extensionsUsed"] = ["KHR_texture_basisu"]
    if fallback:
        doc["images"].append({"uri": "CesiumLogoFlat.png", "mimeType": "image/png"})
        tex["source"] = 1
        shutil.copy(corpus / BOX / "CesiumLogoFlat.png", tmp)
    else:
        doc["extensionsRequired"] = ["KHR_texture_basisu"]
    doc["textures"] = [tex]
    if not glb:
        shutil.copy(corpus / BOX / "BoxTextured0.bin", tmp)
        (tmp / f"{name}.ktx2").write_bytes(data)
        out = tmp / "box.gltf"
        out.write_text(json.dumps(doc))
        return out
    blob = bytearray((corpus / BOX / "BoxTextured0.bin").read_bytes())
    blob += b"\0" * (-len(blob) % 4)
    for img, payload in zip(doc["images"], [data, b""][: len(doc["images"])], strict=True):
        if not payload:
            payload = (tmp / img["uri"]).read_bytes()
        del img["uri"]
        doc["bufferViews"].append(
            {"buffer": 0, "byteOffset": len(blob), "byteLength": len(payload)}
        )
        img["bufferView"] = len(doc["bufferViews"]) - 1
        blob += payload + b"\0" * (-len(payload) % 4)
    doc["buffers"] = [{"byteLength": len(blob)}]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    body += struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    out = tmp / "box.glb"
    out.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return out


def _gltf(path: Path) -> tuple[dict, dict[int, bytes]]:
    """(the JSON, each image's bytes) of a .gltf or .glb."""
    raw = path.read_bytes()
    if raw[:4] != b"glTF":
        doc = json.loads(raw)
        return doc, {
            i: (path.parent / im["uri"]).read_bytes() for i, im in enumerate(doc["images"])
        }
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20 : 20 + n])
    blob = raw[20 + n + 8 :]
    views = doc["bufferViews"]
    out = {}
    for i, im in enumerate(doc["images"]):
        v = views[im["bufferView"]]
        out[i] = blob[v.get("byteOffset", 0) : v.get("byteOffset", 0) + v["byteLength"]]
    return doc, out


def _texture_images(path: Path) -> list[tuple[bytes | None, bytes | None]]:
    """(KTX2 bytes, core-format bytes) of every glTF texture."""
    doc, images = _gltf(path)
    out = []
    for t in doc["textures"]:
        basisu = (t.get("extensions") or {}).get("KHR_texture_basisu", {}).get("source")
        out.append(
            (
                images[basisu] if basisu is not None else None,
                images[t["source"]] if "source" in t else None,
            )
        )
    return out


@pytest.mark.parametrize("name", BASIS)
@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_basis_ktx2_round_trip(name, suffix, corpus, tmp_path):
    src = _box(corpus, tmp_path / "src", name, glb=suffix == ".glb")
    ktx = (corpus / KTX / f"{name}.ktx2").read_bytes()
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    # USD reads a PNG with the transcoder's pixels exactly; the KTX2 is kept beside it
    (png,) = (asset / "textures").glob("*.png")
    assert png.name == (f"{name}.png" if suffix == ".gltf" else "image_0.png")
    want = _three_decode(corpus / KTX / f"{name}.ktx2")
    got = np.rint(read_image(png) * 255).astype(np.uint8)
    assert got.shape == want.shape
    assert np.array_equal(got, want)
    assert png.with_suffix(".ktx2").read_bytes() == ktx
    assert validate_asset(asset).ok
    loaded = ingest.load(asset / "asset.usda")
    assert [t.ktx2 == ktx for t in loaded.textures] == [True]
    # glTF export: the extension's image is the source's KTX2, required as the source had it
    before = khronos(src)
    for out_suffix in (".glb", ".gltf"):
        out = tmp_path / f"out{out_suffix}" / f"box{out_suffix}"
        out.parent.mkdir()
        export_file(asset, out, ExportOptions(write=WriteOptions(force=True)))
        assert _texture_images(out) == [(ktx, None)]
        doc, _ = _gltf(out)
        assert doc["extensionsRequired"] == ["KHR_texture_basisu"]
        after = khronos(out)
        assert after["errors"] == 0, after
        assert after["codes"] <= before["codes"], after["codes"] - before["codes"]
    # USD -> glTF -> USD: the re-ingested GLB gives the same PNG and KTX2 bytes
    again = tmp_path / "again"
    ingest_file(tmp_path / "out.glb" / "box.glb", again)
    assert validate_asset(again).ok
    pngs = sorted((again / "textures").glob("*.png"))
    assert [p.read_bytes() for p in pngs] == [png.read_bytes()]
    assert pngs[0].with_suffix(".ktx2").read_bytes() == ktx


def test_ktx2_with_a_png_fallback_keeps_both(corpus, tmp_path):
    """A texture with a core PNG ``source`` and a KTX2 in the extension: USD reads the PNG the
    artist gave; the export writes both back and does not require the extension."""
    src = _box(corpus, tmp_path / "src", "2d_uastc", fallback=True)
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    logo = (corpus / BOX / "CesiumLogoFlat.png").read_bytes()
    ktx = (corpus / KTX / "2d_uastc.ktx2").read_bytes()
    assert (asset / "textures" / "CesiumLogoFlat.png").read_bytes() == logo
    assert (asset / "textures" / "CesiumLogoFlat.ktx2").read_bytes() == ktx
    assert validate_asset(asset).ok
    out = tmp_path / "out" / "box.glb"
    export_file(asset, out)
    assert _texture_images(out) == [(ktx, logo)]
    doc, _ = _gltf(out)
    assert "extensionsRequired" not in doc
    assert doc["extensionsUsed"] == ["KHR_texture_basisu"]
    after = khronos(out)
    assert after["errors"] == 0 and after["codes"] <= khronos(src)["codes"]


def test_a_usdz_holds_the_png_not_the_ktx2(corpus, tmp_path):
    """A .usdz may hold PNG and JPEG images only (ARKit; UsdUtils' file-extension check, which
    validate runs): it packs the KTX2's PNG, says so, and validates; a glTF from it has the PNG."""
    asset = tmp_path / "asset"
    ingest_file(_box(corpus, tmp_path / "src", "2d_etc1s"), asset)
    usdz = tmp_path / "box.usdz"
    r = export_file(asset, usdz)
    assert any("KTX2 originals are not packed" in w for w in r.warnings)
    names = zipfile.ZipFile(usdz).namelist()
    assert sorted(n for n in names if n.startswith("textures/")) == ["textures/2d_etc1s.png"]
    assert validate_asset(usdz).ok
    out = tmp_path / "out" / "box.glb"
    export_file(usdz, out)
    ((ktx, png),) = _texture_images(out)
    assert ktx is None and png[:8] == b"\x89PNG\r\n\x1a\n"


def test_etc1s_and_uastc_show_one_picture(corpus):
    """The corpus' ETC1S and UASTC files encode one 40x40 picture, 'BASIS' (rows 3-10) above the
    codec's name (rows 14-21): the first line's letters agree, the backgrounds agree to within
    the codecs' loss, and each decode is upright (nothing below row 21)."""
    etc1s, uastc = (
        ktx2.decode((corpus / KTX / f"{n}.ktx2").read_bytes(), n) for n in ("2d_etc1s", "2d_uastc")
    )
    assert etc1s.shape == uastc.shape == (40, 40, 4)
    text = [px[..., :3].min(axis=2) > 150 for px in (etc1s, uastc)]  # the white letters
    first = [t[:12] for t in text]
    assert (first[0] & first[1]).sum() / (first[0] | first[1]).sum() > 0.95
    for t in text:
        assert t[3:11].sum() > 60 and t[14:22].sum() > 60 and t[22:].sum() == 0
    backgrounds = [
        np.median(px[~t][:, :3], axis=0) for px, t in zip((etc1s, uastc), text, strict=True)
    ]
    assert np.abs(backgrounds[0] - backgrounds[1]).max() <= 3


def test_uncompressed_rgba8_ktx2(corpus, tmp_path):
    """An uncompressed KTX2 (vkFormat R8G8B8A8_SRGB) is read by suture itself: level 0 is the
    40x40 'RGBA8' picture, upright, and its 2x2 box-filtered mean matches the file's level 1."""
    data = (corpus / KTX / "2d_rgba8.ktx2").read_bytes()
    hd = ktx2.header(data, "2d_rgba8")
    assert (hd.vk_format, hd.width, hd.height, hd.levels, hd.scheme) == (43, 40, 40, 6, 0)
    px = ktx2.decode(data, "2d_rgba8")
    assert px.shape == (40, 40, 4) and (px[..., 3] == 255).all()
    text = px[..., :3].min(axis=2) > 200
    assert text[3:11].sum() > 60 and text[11:].sum() == 0  # 'RGBA8' on rows 3-10
    off, length, _ = struct.unpack_from("<3Q", data, 80 + 24)  # level 1: 20x20
    level1 = np.frombuffer(data, np.uint8, length, off).reshape(20, 20, 4).astype(float)
    box = px.astype(float).reshape(20, 2, 20, 2, 4).mean(axis=(1, 3))
    assert np.abs(box - level1).mean() < 4.0
    asset = tmp_path / "asset"
    src = tmp_path / "src"
    src.mkdir()
    doc = json.loads((corpus / BOX / "BoxTextured.gltf").read_text())
    doc["images"] = [{"uri": "2d_rgba8.ktx2", "mimeType": "image/ktx2"}]
    shutil.copy(corpus / BOX / "BoxTextured0.bin", src)
    shutil.copy(corpus / KTX / "2d_rgba8.ktx2", src)
    (src / "box.gltf").write_text(json.dumps(doc))
    ingest_file(src / "box.gltf", asset)
    got = np.rint(read_image(asset / "textures" / "2d_rgba8.png") * 255).astype(np.uint8)
    assert np.array_equal(got, px)


def test_ingest_is_byte_identical(corpus, tmp_path):
    src = _box(corpus, tmp_path / "src", "test", glb=True)
    for d in ("a", "b"):
        ingest_file(src, tmp_path / d)
    for f in sorted((tmp_path / "a").rglob("*")):
        if f.is_file():
            assert f.read_bytes() == (tmp_path / "b" / f.relative_to(tmp_path / "a")).read_bytes()


@pytest.mark.parametrize(
    "cut, message",
    [
        (lambda b: b[:60], "KTX2 file of 60 bytes is truncated"),
        (lambda b: b[:300], "KTX2 level 0 (71 bytes at 895) runs past the file's 300 bytes"),
        (
            lambda b: b[:32] + struct.pack("<I", 4) + b[36:],
            "KTX2 texture array not supported (2D textures only)",
        ),
        (lambda b: b[:4] + b"Z" + b[5:], "not a KTX2 file (bad identifier)"),
    ],
)
def test_broken_ktx2_is_one_line_error(corpus, tmp_path, run, cut, message):
    src = _box(corpus, tmp_path / "src", "2d_etc1s")
    ktx = tmp_path / "src" / "2d_etc1s.ktx2"
    ktx.write_bytes(cut(ktx.read_bytes()))
    r = run("ingest", src, "-o", tmp_path / "asset")
    assert r.code == 3
    assert r.err.strip().splitlines() == [f"suture: error: {ktx}: {message}"]
    assert not (tmp_path / "asset").exists()
