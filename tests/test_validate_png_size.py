"""validate's PNG sizes from their headers: where ``png_size`` answers, OpenImageIO (through
``core.images.texture_size``) gives the same size; what it cannot vouch for is left to OpenImageIO."""

from __future__ import annotations

import random
import struct
import zlib
from pathlib import Path

import numpy as np
from suture.pipeline.core.images import texture_size, write_image
from suture.pipeline.core.model import Texture
from suture.pipeline.core.png import png_size
from suture.pipeline.validate.rules.texture import _size

SIG = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, body: bytes, crc_ok: bool = True) -> bytes:
    crc = zlib.crc32(kind + body) ^ (0 if crc_ok else 1)
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)


def _png(w=8, h=8, depth=8, colour=2, rest=(0, 0, 0), chunks=b"") -> bytes:
    header = _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, colour, *rest))
    return SIG + header + chunks + _chunk(b"IDAT", zlib.compress(b"\0" * 9))


def _oiio(data: bytes, tmp_path: Path) -> tuple[int, int] | None:
    return texture_size(Texture(tmp_path / "t.png", "t.png", data=data))


def test_png_size_agrees_with_openimageio_wherever_it_answers(tmp_path):
    write_image(tmp_path / "real.png", np.random.default_rng(0).random((5, 7, 4), np.float32))
    real = (tmp_path / "real.png").read_bytes()
    cases = {
        "real": real,
        "gray": _png(3, 9, 16, 0),
        "interlaced": _png(rest=(0, 0, 1)),
        "16384 a side": _png(16384, 16384),
        "text": _png(chunks=_chunk(b"tEXt", b"k\0v") + _chunk(b"tEXt", b"nonull")),
        "odd eXIf": _png(chunks=_chunk(b"eXIf", b"MM\0*\xff")),
        "odd sRGB twice": _png(chunks=_chunk(b"sRGB", b"\x09") * 2),
    }
    answered = {name: png_size(data) for name, data in cases.items()}
    assert answered == {
        "real": (7, 5),
        "gray": (3, 9),
        "interlaced": (8, 8),
        "16384 a side": (16384, 16384),
        "text": (8, 8),
        "odd eXIf": (8, 8),
        "odd sRGB twice": (8, 8),
    }
    assert {name: _oiio(data, tmp_path) for name, data in cases.items()} == answered
    rng = random.Random(1)  # any byte of the real file's header changed, or the file cut short
    for _ in range(150):
        data = bytearray(real)
        data[rng.randrange(8, 140)] = rng.randrange(256)
        cut = real[: rng.randrange(8, 140)]
        for d in (bytes(data), cut):
            if png_size(d) is not None:
                assert png_size(d) == _oiio(d, tmp_path)


def test_png_size_leaves_what_it_cannot_vouch_for_to_openimageio(tmp_path):
    cases = {
        "palette (needs its PLTE)": _png(colour=3),
        "iCCP (OpenImageIO reads the profile)": _png(chunks=_chunk(b"iCCP", b"p\0\0xx")),
        "bad ancillary CRC": _png(chunks=_chunk(b"gAMA", b"\0\0\xb1\x8f", crc_ok=False)),
        "bad IHDR CRC": _png()[:29] + b"\0\0\0\0" + _png()[33:],
        "16385 wide": _png(16385, 4),
        "bit depth 3": _png(depth=3, colour=0),
        "filter method 1": _png(rest=(0, 1, 0)),
        "interlace 2": _png(rest=(0, 0, 2)),
        "no IDAT": _png()[:33],
        "JPEG": b"\xff\xd8\xff\xe0" + bytes(40),
    }
    assert [name for name, data in cases.items() if png_size(data) is not None] == []
    assert _oiio(cases["palette (needs its PLTE)"], tmp_path) is None
    assert _oiio(cases["bad IHDR CRC"], tmp_path) is None
    assert _oiio(cases["bad ancillary CRC"], tmp_path) == (8, 8)  # libpng warns and goes on
    # the rules' size falls back to OpenImageIO for them, embedded or on disk
    assert _size(Texture(tmp_path / "g.png", "g.png", data=cases["bad ancillary CRC"])) == (8, 8)
    (tmp_path / "g.png").write_bytes(cases["16385 wide"])
    assert _size(Texture(tmp_path / "g.png", "g.png")) == (16385, 4)
    assert _size(Texture(tmp_path / "nope.png", "nope.png")) is None
