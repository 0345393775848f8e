"""Texture sampling shared by every stage: wrap modes, bilinear lookups at st points, sRGB transfer.

Textures are (H, W, C) arrays with row 0 at the top of the image; st points have v up, so texel
(i, j) has its centre at ((i + 0.5) / W, 1 - (j + 0.5) / H).
"""

from __future__ import annotations

import numpy as np
from suture import _native

WRAP_MODES = {"repeat": 0, "clamp": 1, "mirror": 2}  # the native core's wrap codes


def wrap_index(i: np.ndarray, n: int, mode: str) -> np.ndarray:
    """Integer texel indices wrapped into [0, n) by a wrap mode ("repeat", "clamp" or "mirror")."""
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    if mode == "mirror":
        period = 2 * n
        i = np.mod(i, period)
        return np.where(i >= n, period - 1 - i, i)
    return np.mod(i, n)


def bilinear(
    tex: np.ndarray, uv: np.ndarray, wrap=("repeat", "repeat"), table: np.ndarray | None = None
) -> np.ndarray:
    """(N, C) float64 bilinear lookups of an (H, W, C) texture at st points, natively; (N,) for an
    (H, W) texture. With ``table`` (256 float32), a uint8 texture's codes stand for ``table[code]``:
    the lookups of ``table[tex]`` without making it (``srgb_table()``: of the linear values)."""
    extra = {}
    if table is not None:
        if tex.dtype != np.uint8:
            raise ValueError(f"bilinear: a table goes with a uint8 texture, not {tex.dtype}")
        t, extra["table"] = tex, np.ascontiguousarray(table, np.float32)
    else:
        t = tex if tex.dtype in (np.float32, np.float64) else tex.astype(np.float64)
    t = np.ascontiguousarray(t if t.ndim == 3 else t[..., None])
    out = _native.bilinear(
        t,
        np.ascontiguousarray(uv, np.float64).reshape(-1, 2),
        WRAP_MODES[wrap[0]],
        WRAP_MODES[wrap[1]],
        **extra,
    )
    return out if tex.ndim == 3 else out[:, 0]


def bilinear_stencils(uv: np.ndarray, w: int, h: int, wrap) -> tuple[np.ndarray, np.ndarray]:
    """The stencils ``bilinear`` reads at st points: (N, 4) flat texel indices (row-major) and
    (N, 4) weights."""
    x = uv[:, 0] * w - 0.5
    y = (1.0 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = wrap_index(x0, w, wrap[0]), wrap_index(x0 + 1, w, wrap[0])
    ya, yb = wrap_index(y0, h, wrap[1]), wrap_index(y0 + 1, h, wrap[1])
    idx = np.stack([ya * w + xa, ya * w + xb, yb * w + xa, yb * w + xb], 1)
    wts = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    return idx, wts


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values (0..1, or uint8 codes 0..255) to linear, float32; uint8 goes through a
    256-entry table (the values of the codes as OpenImageIO makes them floats, code * (1 / 255) in
    float32, converted: the same result without a float pass over the image)."""
    if c.dtype == np.uint8:
        return _SRGB_TABLE[c]
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


_SRGB_TABLE = srgb_to_linear(np.arange(256, dtype=np.float32) * np.float32(1 / 255))
_SRGB_TABLE.flags.writeable = False


def srgb_table() -> np.ndarray:
    """The 256 linear float32 values of the sRGB codes, as ``srgb_to_linear`` gives them (read-only)."""
    return _SRGB_TABLE


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """Linear values to sRGB encoding, clipped to 0..1."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)
