"""Per-pixel seeded random numbers and sample directions.

Every random number is a hash of (final-image pixel, sample index, dimension), so a
pixel evaluated by I-Render draws exactly the numbers the reference image drew.
"""

from __future__ import annotations

import numpy as np


def _mix(x: np.ndarray) -> np.ndarray:
    """lowbias32 integer hash (Wellons), on uint32 arrays."""
    x = x.astype(np.uint32)
    with np.errstate(over="ignore"):
        x ^= x >> np.uint32(16)
        x *= np.uint32(0x7FEB352D)
        x ^= x >> np.uint32(15)
        x *= np.uint32(0x846CA68B)
        x ^= x >> np.uint32(16)
    return x


def uniform(pixel: np.ndarray, samples: int, dim: int) -> np.ndarray:
    """(n, samples) floats in [0, 1) for pixels ``pixel`` (final-image linear index)."""
    s = np.arange(samples, dtype=np.uint32)
    with np.errstate(over="ignore"):
        key = _mix(
            pixel.astype(np.uint32)[:, None] * np.uint32(0x9E3779B1)
            ^ _mix(s * np.uint32(0x85EBCA77) + np.uint32(dim * 0x27D4EB2F + 1))[None, :]
        )
    return (key >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


def onb(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent frame (t, b) of unit normals (Duff et al. 2017)."""
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] * n[:, 0] * a, sign * b, -sign * n[:, 0]], axis=1)
    bt = np.stack([b, sign + n[:, 1] * n[:, 1] * a, -n[:, 1]], axis=1)
    return t, bt


def cosine_hemisphere(n: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """(n, s, 3) cosine-weighted directions around unit normals ``n`` from (n, s) uniforms."""
    r = np.sqrt(u1)
    phi = 2.0 * np.pi * u2
    x, y, z = r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1.0 - u1))
    t, b = onb(n)
    return (
        x[..., None] * t[:, None, :] + y[..., None] * b[:, None, :] + z[..., None] * n[:, None, :]
    )


def sphere_points(center: np.ndarray, radius: float, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """(n, s, 3) uniform points on a sphere's surface from (n, s) uniforms."""
    z = 1.0 - 2.0 * u1
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * u2
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
    return center + radius * d
