"""Image I/O through OpenImageIO."""

from __future__ import annotations

import atexit
import os
import shutil
import struct
import sys
import tempfile
import threading
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
from suture.pipeline.core import png
from suture.pipeline.core.errors import InputError, SutureError
from suture.pipeline.core.files import regular_file
from suture.pipeline.core.limits import current
from suture.pipeline.core.staging import mkstemp_beside, publish

_quiet_lock = threading.Lock()
_quiet = {"depth": 0, "saved": -1}


@contextmanager
def _codec_quiet() -> Iterator[None]:
    """The process' stderr (file descriptor 2) sent to /dev/null for the block: libpng and libjpeg
    print their complaints there themselves ("libpng error: IDAT: ..."), which OpenImageIO also
    returns, and suture reports as its own one-line error. Blocks of several threads nest: the
    first one in redirects, the last one out restores."""
    with _quiet_lock:
        if _quiet["depth"] == 0:
            sys.stderr.flush()
            _quiet["saved"] = os.dup(2)
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
            os.close(null)
        _quiet["depth"] += 1
    try:
        yield
    finally:
        with _quiet_lock:
            _quiet["depth"] -= 1
            if _quiet["depth"] == 0:
                os.dup2(_quiet["saved"], 2)
                os.close(_quiet["saved"])


def read_image(
    path: str | Path, keep_8bit: bool = False, what: str = "image", straight_alpha: bool = False
) -> np.ndarray:
    """(H, W, C) float32 pixels, row 0 at the top of the file; 8-bit data maps to 0..1. With
    ``keep_8bit``, a file of 8-bit channels comes as its uint8 values (no float copy). ``what``
    names the file in errors ("texture"). OpenImageIO premultiplies colour by alpha on reading;
    ``straight_alpha``: the colour values as the file holds them."""
    with _codec_quiet():
        return _read_image(path, keep_8bit, what, straight_alpha)


def _read_image(path: str | Path, keep_8bit: bool, what: str, straight: bool) -> np.ndarray:
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    regular_file(path, what)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        why = (oiio.geterror() or "not an image").strip().splitlines()
        raise InputError(f"cannot read {what}: {why[0] if why else 'not an image'}", path)
    spec = inp.spec()
    inp.close()
    current().check_pixels(int(spec.width), int(spec.height), what, path)
    if straight:
        config = oiio.ImageSpec()
        config.attribute("oiio:UnassociatedAlpha", 1)
        buf = oiio.ImageBuf(str(path), 0, 0, config)
    else:
        buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise InputError(f"cannot read {what}: {buf.geterror().splitlines()[0]}", path)
    raw = keep_8bit and buf.spec().format == oiio.UINT8
    px = buf.get_pixels(oiio.UINT8 if raw else oiio.FLOAT)
    if px is None or buf.has_error:
        raise InputError(
            f"cannot decode {what}: {buf.geterror().splitlines()[0] if buf.has_error else 'no pixels'}",
            path,
        )
    dtype = np.uint8 if raw else np.float32
    return np.asarray(px, dtype=dtype).reshape(buf.spec().height, buf.spec().width, -1)


_scratch = threading.local()  # (process id, folder) of each thread's embedded images


def _scratch_folder() -> Path:
    """This thread's folder for embedded images written out for OpenImageIO (which reads files),
    made once per thread and process and removed at exit: a folder made and removed per image
    costs a millisecond or more on a journaling file system, a file in it a twentieth of that."""
    pid, folder = getattr(_scratch, "folder", (0, None))
    if pid != os.getpid() or not folder.is_dir():  # a forked child makes its own
        folder = Path(tempfile.mkdtemp(prefix="suture-images-"))
        atexit.register(_remove_scratch, folder, os.getpid())
        _scratch.folder = (os.getpid(), folder)
    return folder


def _remove_scratch(folder: Path, pid: int) -> None:
    if os.getpid() == pid:  # not a forked child's inherited handler
        shutil.rmtree(folder, ignore_errors=True)


def _with_file(tex, fn):
    """``fn(path)`` on a model Texture: its file, or its embedded bytes in a temporary file of
    the texture's own name (which OpenImageIO's messages quote)."""
    if tex.data is None:
        return fn(tex.path)
    p = _scratch_folder() / (Path(tex.name).name or "image.png")
    try:
        p.write_bytes(tex.data)
        return fn(p)
    except InputError as e:  # named by the file it came in, not the temporary one
        problem = e.problem.replace(f'"{p}"', tex.name).replace(str(p), tex.name)
        raise InputError(
            f"embedded image {tex.name}: {problem}", tex.container or tex.path
        ) from None
    finally:
        p.unlink(missing_ok=True)


def read_texture(tex, keep_8bit: bool = False, straight_alpha: bool = False) -> np.ndarray:
    """``read_image`` of a model Texture, embedded or on disk."""
    return _with_file(
        tex, lambda p: read_image(p, keep_8bit, "texture", straight_alpha=straight_alpha)
    )


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_structure(data: bytes) -> str | None:
    """What is wrong with a PNG's chunk structure (each chunk whole, its CRC right, IEND last),
    or None: libpng stops decoding at the pixels it needs, so a file cut after them still reads."""
    pos = len(PNG_SIGNATURE)
    view = memoryview(data)  # the CRCs read the chunks in place, not copies of them
    while pos + 8 <= len(data):
        (length,) = struct.unpack_from(">I", data, pos)
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        name = kind.decode("latin-1")
        if end > len(data):
            return f"truncated PNG: chunk {name!r} at byte {pos} runs past the end of the file"
        if zlib.crc32(view[pos + 4 : end - 4]) != struct.unpack_from(">I", data, end - 4)[0]:
            return f"corrupt PNG: chunk {name!r} at byte {pos} fails its CRC"
        if kind == b"IEND":
            return None
        pos = end
    return "truncated PNG: no IEND chunk"


def _jpeg_structure(data: bytes) -> str | None:
    """What is wrong with a JPEG's marker structure (every segment whole, the entropy-coded data
    of each scan followed by a marker, EOI at the end), or None: libjpeg decodes a cut file to the
    end, filling what is missing with grey, and calls it a warning."""
    pos = 2
    while True:
        if pos + 2 > len(data) or data[pos] != 0xFF:
            return f"truncated JPEG: no marker at byte {pos}" if pos < len(data) else "truncated JPEG: no end-of-image marker"  # fmt: skip
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker == 0xD9:
            return None
        if marker == 0x01 or 0xD0 <= marker <= 0xD7:
            pos += 2
            continue
        if pos + 4 > len(data):
            return "truncated JPEG: no end-of-image marker"
        (length,) = struct.unpack_from(">H", data, pos + 2)
        pos += 2 + length
        if length < 2 or pos > len(data):
            return f"truncated JPEG: segment 0xFF{marker:02X} runs past the end of the file"
        if marker == 0xDA:  # a scan: entropy-coded data up to the next marker (not FF00, RSTn)
            while True:
                pos = data.find(b"\xff", pos)
                if pos < 0 or pos + 1 >= len(data):
                    return "truncated JPEG: no end-of-image marker"
                nxt = data[pos + 1]
                if nxt == 0 or 0xD0 <= nxt <= 0xD7 or nxt == 0xFF:
                    pos += 1 if nxt == 0xFF else 2
                    continue
                break


def verify_texture(tex, owner: str | Path | None = None) -> None:
    """Decodes a model Texture whole, its header's size checked against the pixel limit first, and
    drops the pixels (a PNG that ``png.decodes`` vouches for is not decoded: its rows are inflated
    and counted): a truncated file, or one whose header claims more than its data holds, is an
    InputError naming the texture's file (an embedded one: ``owner``, the file holding it) before
    anything copies it. A KTX2 texture's pixels are suture's own decode, made on reading."""
    if tex.missing or tex.ktx2 is not None:
        return
    data = tex.read_bytes()
    wrong = None
    if data.startswith(PNG_SIGNATURE):
        wrong = _png_structure(data)
    elif data.startswith(b"\xff\xd8"):
        wrong = _jpeg_structure(data)
    if wrong is not None:
        if tex.data is None:
            raise InputError(wrong, tex.path)
        raise InputError(f"embedded texture {tex.name}: {wrong}", owner)
    try:
        size = png.png_size(data)
        if size is not None:
            current().check_pixels(*size, "texture", tex.path)
            # every row there, without OpenImageIO's decode (twice the time); _png_structure
            # checked the CRCs
            if png.decodes(data, crcs_checked=True):
                return
        _with_file(tex, lambda p: read_image(p, keep_8bit=True, what="texture"))
    except InputError as e:
        if tex.data is None:
            raise
        raise InputError(f"embedded texture {tex.name}: {e.problem}", owner) from None


def texture_size(tex) -> tuple[int, int] | None:
    """``image_size`` of a model Texture, embedded or on disk. An embedded PNG is written out up
    to its first IDAT chunk's header only: all that libpng reads to open it (its header and the
    chunks before its pixels), not the pixels (a 2048² texture's 12 MB written per GLB). A texture
    suture makes (``Texture.make``) and has not made yet: the size it will have, from its sources."""
    if tex.make is not None and tex.__dict__.get("_data") is None and hasattr(tex.make, "size"):
        return tex.make.size()
    if tex.data is not None and tex.data.startswith(PNG_SIGNATURE):
        head = _png_head(tex.data)
        if head is not None:
            return _with_file(replace(tex, data=head), image_size)
    return _with_file(tex, image_size)


def _png_head(data: bytes) -> bytes | None:
    """A PNG's bytes up to and with its first IDAT chunk's length and type, None when no whole
    chunk before it says IDAT."""
    pos = len(PNG_SIGNATURE)
    while pos + 8 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        if kind == b"IDAT":
            return data[: pos + 8]
        pos += 12 + length
    return None


KTX2_IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"


def image_size(path: str | Path) -> tuple[int, int] | None:
    """(width, height) from the file header, or None when unreadable. KTX2 (which OpenImageIO
    does not read) from its own header: pixelWidth and pixelHeight."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    if not os.path.isfile(path):  # a FIFO or a device is never opened
        return None
    try:
        with open(path, "rb") as f:
            head = f.read(28)
    except OSError:
        return None
    if head.startswith(KTX2_IDENTIFIER):
        if len(head) < 28:
            return None
        width, height = struct.unpack_from("<2I", head, 20)
        return (width, max(height, 1)) if width else None
    with _codec_quiet():  # libpng prints its complaint about a bad file to stderr
        inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None
    spec = inp.spec()
    inp.close()
    return int(spec.width), int(spec.height)


WRITE_ROWS = 256  # rows of an image ``write_image`` hands OpenImageIO at a time


def write_image(
    path: str | Path,
    pixels: np.ndarray,
    fmt: str = "uint8",
    attributes: dict | None = None,
    channel_names: list[str] | None = None,
    png_level: int | None = None,
    png_filter: int | None = None,
) -> None:
    """Writes (H, W, C) pixels (0..1 floats, or uint8) atomically, with no timestamp metadata.
    ``png_level``: a PNG's zlib level (0-9; None: OpenImageIO's 6); ``png_filter``: libpng's row
    filters to choose from (PNG_FILTER_NONE 8, SUB 16, UP 32, AVG 64, PAETH 128, or a sum; None: all).

    ``fmt`` is "uint8", "float" or "uint32" (integers written as they are; both zip-compressed in
    EXR); ``attributes`` become string metadata of the file, ``channel_names`` name the channels.
    """
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    path = Path(path)
    px = np.ascontiguousarray(pixels)
    h, w = px.shape[:2]
    c = 1 if px.ndim == 2 else px.shape[2]
    kind = {"uint8": oiio.UINT8, "uint32": oiio.UINT32}.get(fmt, oiio.FLOAT)
    spec = oiio.ImageSpec(w, h, c, kind)
    if channel_names is not None:
        spec.channelnames = tuple(channel_names)
    if fmt != "uint8":
        spec.attribute("compression", "zip")
    if png_level is not None:
        spec.attribute("png:compressionLevel", int(png_level))
    if png_filter is not None:
        spec.attribute("png:filter", int(png_filter))
    spec.attribute(
        "DateTime", ""
    )  # OIIO stamps the wall clock otherwise: outputs must be reproducible
    for k, v in sorted((attributes or {}).items()):
        spec.attribute(k, v)
    if fmt == "uint32":
        px = px.astype(np.uint32, copy=False)
    elif px.dtype == np.uint8 and fmt != "uint8":
        px = px.astype(np.float32) / 255.0
    as_is = fmt == "uint32" or (fmt == "uint8" and px.dtype == np.uint8)  # 8 bits in, 8 bits out
    if not as_is:
        px = px.astype(np.float32, copy=False)
    write_rows(path, spec, lambda y0, y1: px[y0:y1].reshape(y1 - y0, w, c))


def write_rows(path: str | Path, spec, rows: Callable[[int, int], np.ndarray]) -> None:
    """Writes an image of ``spec`` (an OpenImageIO ImageSpec) atomically, its rows y0 .. y1 given by
    ``rows(y0, y1)`` as (y1 - y0, W, C) pixels, WRITE_ROWS rows at a time: OpenImageIO converts what
    it is given into the file's type in a buffer of its own (the whole image's made a 4096² float
    texture's write 0.25 GB larger than the texture), and the file's bytes are the same as from the
    whole image (OpenEXR compresses whole line blocks however the scanlines arrive)."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are written

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = mkstemp_beside(path, path.suffix)
    os.close(fd)
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec):
            raise SutureError(f"cannot write image: {oiio.geterror()}", path)
        ok = True
        for y0 in range(0, spec.height, WRITE_ROWS):
            y1 = min(spec.height, y0 + WRITE_ROWS)
            ok = ok and out.write_scanlines(y0, y1, 0, rows(y0, y1))
        out.close()
        if not ok:
            raise SutureError(f"cannot write image: {out.geterror()}", path)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
