"""Textures made of other textures' channels, where a material's inputs come from textures laid out
otherwise than glTF's slots read them (roughness in G and metallic in B of one texture, opacity in
base colour's alpha, occlusion in R): a DCC's USD connects ``roughness`` to one texture's
``outputs:r`` and ``metallic`` to another's, an OBJ names a map per value. The packed texture is an
8-bit RGBA PNG at the size of its largest source, made the first time its bytes are needed
(``model.Texture.make``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.images import read_texture
from suture.pipeline.core.model import Texture
from suture.pipeline.core.png import write_png

CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


@dataclass(frozen=True)
class Channel:
    """One channel of a texture, as a shader reads it: ``value * scale + bias``, clamped to 0..1;
    ``srgb``: the texture's values are sRGB-encoded and the channel is data (decoded first)."""

    texture: Texture
    channel: int  # 0..3: r, g, b, a
    scale: float = 1.0
    bias: float = 0.0
    srgb: bool = False


Source = Channel | float  # a channel, or a constant 0..1 for every pixel


@dataclass(frozen=True)
class Packed:
    """The PNG whose channel k (R, G, B, A) is ``sources[k]``."""

    sources: tuple[Source, Source, Source, Source]

    def __call__(self) -> bytes:
        return write_png(packed_pixels(self.sources))


@dataclass(frozen=True)
class PngOf:
    """The PNG of another image (a WebP a glTF carried): its 8-bit pixels as they are."""

    source: Texture

    def __call__(self) -> bytes:
        px = read_texture(self.source, keep_8bit=True, straight_alpha=True)
        if px.dtype != np.uint8:
            px = np.rint(np.clip(px, 0.0, 1.0) * 255.0).astype(np.uint8)
        c = px.shape[2]
        grey = px[..., :1] if c < 3 else px[..., :3]
        rgb = np.repeat(grey, 3, axis=2) if c < 3 else grey
        alpha = px[..., c - 1 : c] if c in (2, 4) else np.full((*px.shape[:2], 1), 255, np.uint8)
        return write_png(np.concatenate([rgb, alpha], axis=2))


def _channel(pixels: np.ndarray, k: int) -> np.ndarray:
    """Channel ``k`` of (H, W, C) pixels as a shader samples it: a grey image's r, g and b are its
    grey, an image without alpha has alpha 1."""
    c = pixels.shape[2]
    if k == 3:
        return pixels[..., c - 1] if c in (2, 4) else np.ones(pixels.shape[:2], np.float32)
    return pixels[..., 0] if c < 3 else pixels[..., k]


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _resized(v: np.ndarray, h: int, w: int) -> np.ndarray:
    """Bilinear resampling of one channel to (h, w), pixel centres to pixel centres."""
    if v.shape == (h, w):
        return v

    def axis(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.clip((np.arange(m) + 0.5) * n / m - 0.5, 0, n - 1)
        lo = np.floor(x).astype(np.int64)
        hi = np.minimum(lo + 1, n - 1)
        return lo, hi, (x - lo).astype(np.float32)

    y0, y1, fy = axis(v.shape[0], h)
    x0, x1, fx = axis(v.shape[1], w)
    top = v[y0][:, x0] * (1 - fx) + v[y0][:, x1] * fx
    bottom = v[y1][:, x0] * (1 - fx) + v[y1][:, x1] * fx
    return top * (1 - fy[:, None]) + bottom * fy[:, None]


def packed_pixels(sources: tuple[Source, ...]) -> np.ndarray:
    """(H, W, 4) uint8 pixels of ``sources`` (see ``Packed``); 1x1 when every source is a constant."""
    read: dict[int, np.ndarray] = {}
    for s in sources:
        if isinstance(s, Channel) and id(s.texture) not in read:
            read[id(s.texture)] = read_texture(s.texture, straight_alpha=True)
    h = max((p.shape[0] for p in read.values()), default=1)
    w = max((p.shape[1] for p in read.values()), default=1)
    out = np.empty((h, w, 4), np.uint8)
    for k, s in enumerate(sources):
        if isinstance(s, Channel):
            v = _channel(read[id(s.texture)], s.channel).astype(np.float32)
            if s.srgb:
                v = _srgb_to_linear(v)
            v = _resized(v * np.float32(s.scale) + np.float32(s.bias), h, w)
        else:
            v = np.full((h, w), float(s), np.float32)
        out[..., k] = np.rint(np.clip(v, 0.0, 1.0) * 255.0).astype(np.uint8)
    return out
