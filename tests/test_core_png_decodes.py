"""``core.png.decodes``: the PNGs it vouches for decode whole through OpenImageIO (so export and
validate skip that decode), and a PNG whose rows are short, long, badly filtered or not one zlib
stream is left to OpenImageIO, whose error the user sees."""

from __future__ import annotations

import random
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.images import read_image, verify_texture, write_image
from suture.pipeline.core.model import Texture
from suture.pipeline.core.png import decodes

SIG = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _png(
    w: int, h: int, rows: bytes, depth=8, colour=2, interlace=0, idats=1, between=b""
) -> bytes:
    """A PNG of these filtered rows' bytes, its zlib stream split over ``idats`` chunks."""
    header = _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, interlace))
    z = zlib.compress(rows)
    cut = [len(z) * k // idats for k in range(idats + 1)]
    parts = [_chunk(b"IDAT", z[a:b]) for a, b in zip(cut[:-1], cut[1:], strict=True)]
    return SIG + header + parts[0] + between + b"".join(parts[1:]) + _chunk(b"IEND", b"")


def _rows(w: int, h: int, channels: int, filt: int = 0, seed: int = 0) -> bytes:
    px = np.random.default_rng(seed).integers(0, 256, (h, w * channels), np.uint8)
    return np.c_[np.full((h, 1), filt, np.uint8), px].tobytes()


def _oiio_decodes(data: bytes, tmp_path: Path) -> bool:
    p = tmp_path / "t.png"
    p.write_bytes(data)
    try:
        read_image(p, keep_8bit=True)
    except InputError:
        return False
    return True


def test_written_pngs_are_vouched_for(tmp_path):
    rng = np.random.default_rng(0)
    for channels in (1, 2, 3, 4):
        for fmt in ("uint8", "uint16"):
            p = tmp_path / f"{channels}-{fmt}.png"
            write_image(p, rng.random((37, 53, channels), np.float32), fmt)
            assert decodes(p.read_bytes()), p.name
    # rows over several IDATs, every filter type, a 1-bit grey image (rows of 8 pixels a byte)
    for filt in range(5):
        assert decodes(_png(9, 7, _rows(9, 7, 3, filt), idats=4))
    assert decodes(_png(13, 5, _rows(2, 5, 1), depth=1, colour=0))


@pytest.mark.parametrize(
    "case",
    ["rows short", "rows long", "filter 5", "interlaced", "chunk between IDATs", "data after the stream",
     "corrupt stream", "palette", "no IEND"],
)  # fmt: skip
def test_what_it_cannot_vouch_for_is_left_to_openimageio(case, tmp_path):
    rows = _rows(8, 8, 3)
    data = {
        "rows short": lambda: _png(8, 9, rows),  # the header claims a row more than the data holds
        "rows long": lambda: _png(8, 7, rows),
        "filter 5": lambda: _png(8, 8, _rows(8, 8, 3, 5)),
        "interlaced": lambda: _png(8, 8, rows, interlace=1),
        "chunk between IDATs": lambda: _png(8, 8, rows, idats=2, between=_chunk(b"tEXt", b"k\0v")),
        "data after the stream": lambda: (
            _png(8, 8, rows)[:-12].replace(b"IEND", b"")
            + _chunk(b"IDAT", b"\x00\x01")
            + _chunk(b"IEND", b"")
        ),
        "corrupt stream": lambda: (
            _png(8, 8, rows)[:33]
            + _chunk(b"IDAT", zlib.compress(rows)[:-4] + b"\0\0\0\0")
            + _chunk(b"IEND", b"")
        ),
        "palette": lambda: _png(8, 8, _rows(8, 8, 1), colour=3),
        "no IEND": lambda: _png(8, 8, rows)[:-12],
    }[case]()
    assert not decodes(data)
    if case in ("rows short", "filter 5", "corrupt stream"):
        assert not _oiio_decodes(data, tmp_path)  # and libpng refuses it too


def test_a_lying_header_is_still_refused_with_libpngs_words(tmp_path):
    data = _png(8, 4096, _rows(8, 8, 3))
    with pytest.raises(InputError, match="Not enough image data"):
        verify_texture(Texture(tmp_path / "t.png", "t.png", data=data), tmp_path / "owner.glb")


def test_whatever_it_vouches_for_decodes_through_openimageio(tmp_path):
    """Any byte changed (the CRC of its chunk mended, so only its content differs)."""
    real = _png(16, 12, _rows(16, 12, 4), colour=6, idats=3)
    rng = random.Random(2)
    for _ in range(300):
        data = bytearray(real)
        at = rng.randrange(8, len(data))
        data[at] = rng.randrange(256)
        # mend the CRC of the chunk that holds the byte: what is left is the chunk's content
        pos = 8
        while pos + 12 <= len(data):
            (length,) = struct.unpack_from(">I", data, pos)
            end = pos + 12 + length
            if pos <= at < end - 4 and end <= len(data):
                struct.pack_into(">I", data, end - 4, zlib.crc32(bytes(data[pos + 4 : end - 4])))
                break
            if end > len(data):
                break
            pos = end
        d = bytes(data)
        if decodes(d):
            assert _oiio_decodes(d, tmp_path), at
