"""Images out: linear EXR with the settings as metadata, sRGB PNG, AOVs and comparison metrics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import OutputExists, UsageError
from suture.pipeline.core.images import write_image
from suture.pipeline.core.sampling import linear_to_srgb
from suture.pipeline.render import png

MASK_COLORS = {
    0: (0.2, 0.8, 0.2),
    1: (0.2, 0.4, 1.0),
    2: (1.0, 0.2, 0.2),
    3: (1.0, 0.7, 0.1),
}  # reused, interpolated, evaluated, first hit evaluated with its lighting interpolated
PNG_LEVEL = 1  # see write
PNG_FILTER = 32  # libpng's PNG_FILTER_UP alone, see write


def write(
    path: Path,
    rgba: np.ndarray,
    metadata: dict | None = None,
    force: bool = False,
    linear_data: bool = False,
) -> None:
    """Writes (H, W, 4) linear RGBA: .exr as float with metadata, .png as 8-bit sRGB (or as data when ``linear_data``)."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExists(path)
    ext = path.suffix.lower()
    if ext not in (".exr", ".png"):
        raise UsageError(f"unsupported image format '{ext or path.name}' (use .exr or .png)", path)
    px = np.ascontiguousarray(rgba, dtype=np.float32)
    attributes = {
        f"suture:{k}": json.dumps(v) if not isinstance(v, str) else v
        for k, v in (metadata or {}).items()
    }
    if ext == ".png":
        alpha = _codes(px[..., 3]) if px.ndim == 3 and px.shape[2] == 4 else None
        if PNG_FILTER == 32 and png.writes(px.shape, alpha, attributes):
            # OpenImageIO's bytes, without importing it (see png); rows made while others compress
            png.write_png(path, px.shape, lambda a, b: _eight_bit(px[a:b], linear_data), attributes,
                          PNG_LEVEL)  # fmt: skip
            return
        px = _eight_bit(px, linear_data)  # straight to 8 bits: the rounded values, no float image
    # zlib level 1: a 1025² PNG in 0.07 s of CPU instead of 0.23 s at the default 6 (about a quarter of a
    # close I-Render's whole process), 23% more bytes; each row filtered by the row above (up) instead of
    # libpng trying all five filters on every row: 0.024 s instead of 0.046 s for CesiumMan's close view,
    # 1.4% more bytes. The pixels are the same.
    write_image(path, px, "float" if ext == ".exr" else "uint8", attributes, png_level=PNG_LEVEL,
                png_filter=PNG_FILTER)  # fmt: skip


CONVERT_ROWS = 32  # rows converted to 8 bits at a time: their float temporaries stay in the cache


def _codes(values: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """0..1 values as 8-bit codes (clipped and rounded), into ``out`` when given."""
    if out is None:
        out = np.empty(values.shape, np.uint8)
    np.rint(np.clip(values, 0, 1) * 255, out=out, casting="unsafe")
    return out


def _eight_bit(px: np.ndarray, linear_data: bool) -> np.ndarray:
    """(H, W, C) float pixels as 8-bit codes: sRGB-encoded (or as they are, ``linear_data``), clipped to
    0..1 and rounded, alpha clipped and rounded; a block of rows at a time (the same values, in half the time of
    the whole image's temporaries, which fault in fresh pages)."""
    out = np.empty(px.shape, np.uint8)
    for a in range(0, len(px), CONVERT_ROWS):
        block = px[a : a + CONVERT_ROWS]
        rgb = block[..., :3] if linear_data else linear_to_srgb(block[..., :3])
        _codes(rgb, out[a : a + CONVERT_ROWS, :, :3])
        _codes(block[..., 3:], out[a : a + CONVERT_ROWS, :, 3:])
    return out


TILE = 16  # the worst tile's side: a mean over the image hides a smoothed detail, a tile's mean does not


def worst_tile(values: np.ndarray, tile: int = TILE) -> float:
    """The largest mean of ``values`` (H, W) over the tiles of a ``tile`` x ``tile`` grid (edge tiles
    partial)."""
    h, w = values.shape
    ny, nx = -(-h // tile), -(-w // tile)
    rows = np.repeat(np.arange(ny), tile)[:h]
    cols = np.repeat(np.arange(nx), tile)[:w]
    cell = (rows[:, None] * nx + cols[None, :]).ravel()
    sums = np.bincount(cell, weights=values.ravel(), minlength=ny * nx)
    counts = np.bincount(cell, minlength=ny * nx)
    return float((sums / counts).max())


def metrics(reference: np.ndarray, test: np.ndarray) -> dict:
    """PSNR (dB, on sRGB values 0..1), mean FLIP (OpenImageIO's FLIP_diff, LDR) and the worst 16 x 16
    tile's mean FLIP between two linear images."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    def buf(img):
        b = oiio.ImageBuf(oiio.ImageSpec(img.shape[1], img.shape[0], 3, oiio.FLOAT))
        b.set_pixels(
            oiio.ROI(), np.ascontiguousarray(linear_to_srgb(img[..., :3]), dtype=np.float32)
        )
        return b

    a, b = buf(reference), buf(test)
    cmp = oiio.ImageBufAlgo.compare(a, b, 0.0, 0.0)
    flip = oiio.ImageBufAlgo.FLIP_diff(a, b, hdr=0)
    fmap = np.asarray(flip.get_pixels(oiio.FLOAT)).reshape(
        reference.shape[0], reference.shape[1], -1
    )[..., 0]
    mse = float(np.mean((linear_to_srgb(reference[..., :3]) - linear_to_srgb(test[..., :3])) ** 2))
    psnr = float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))
    return {
        "psnr": psnr,
        "mean_flip": float(fmap.mean()),
        "worst_tile_flip": worst_tile(fmap),
        "max_error": float(cmp.maxerror),
        "flip_map": fmap,
    }


def heat(values: np.ndarray) -> np.ndarray:
    """A black-red-yellow-white ramp of values in [0, 1], as (H, W, 4) data."""
    v = np.clip(values, 0, 1)
    rgb = np.stack([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], -1)
    return np.concatenate([rgb, np.ones(v.shape + (1,))], -1).astype(np.float32)
