"""Textures made of other textures' channels, where a material's inputs come from textures laid out
otherwise than glTF's slots read them (roughness in G and metallic in B of one texture, opacity in
base colour's alpha, occlusion in R): a DCC's USD connects ``roughness`` to one texture's
``outputs:r`` and ``metallic`` to another's, an OBJ names a map per value. The packed texture is an
8-bit RGBA PNG as wide as its widest source and as high as its highest, made the first time its
bytes are needed
(``model.Texture.make``); its size is known from its sources' headers before."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from suture.pipeline.core.images import read_texture, texture_size
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Texture, TextureRef
from suture.pipeline.core.names import unique_file
from suture.pipeline.core.png import write_png

CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}
AVERAGE, LUMINANCE, MAXIMUM = 4, 5, 6  # single values made of r, g and b (MDL's mono modes)


@dataclass(frozen=True)
class Channel:
    """One channel of a texture, as a shader reads it: ``value * scale + bias``, clamped to 0..1.
    ``srgb``: the values are sRGB-encoded data, decoded first; None: as UsdUVTexture's ``auto``
    (and MDL's default gamma) take it, sRGB for an 8-bit image of 3 or 4 channels. Alpha is
    never decoded."""

    texture: Texture
    channel: int  # 0..3: r, g, b, a; AVERAGE, LUMINANCE, MAXIMUM of r, g, b
    scale: float = 1.0
    bias: float = 0.0
    srgb: bool | None = False


Source = Channel | float  # a channel, or a constant 0..1 for every pixel


def srgb_of(color_space: str) -> bool | None:
    """A colour space name as ``Channel.srgb`` takes it (anything but sRGB and raw: auto)."""
    return {"sRGB": True, "raw": False}.get(color_space)


def unit(values) -> tuple[float, ...]:
    """Values clamped to 0..1, as floats (a factor)."""
    return tuple(float(x) for x in np.clip(np.asarray(values, float), 0.0, 1.0))


@dataclass(frozen=True)
class TextureUse:
    """A material input's texture: the shader that reads it, the material's use of it (its UV set
    and sampler; the texture index is the reader's to give), the channel (None for a colour's rgb)
    and that channel as a packing source."""

    shader: object
    ref: TextureRef
    channel: int | None
    source: Channel

    @property
    def plain(self) -> bool:
        """Whether the channel is read as the texture holds it (no scale, bias or decode)."""
        s = self.source
        return s.scale == 1.0 and s.bias == 0.0 and (s.srgb is False or self.channel == 3)


def same_place(a: TextureRef, b: TextureRef) -> bool:
    """Whether two uses read through the same UV set and sampler."""
    return a.uv_set == b.uv_set and a.sampler == b.sampler


def same_use(a: TextureUse, b: TextureUse) -> bool:
    """Whether two inputs read one texture through the same UV set and sampler."""
    return a.source.texture is b.source.texture and same_place(a.ref, b.ref)


def gltf_layout(rough: TextureUse | None, metal: TextureUse | None) -> bool:
    """Whether roughness and metallic come as glTF reads them: G and B of one texture, unbiased,
    data as it is (their scales are glTF's factors)."""
    return (
        rough is not None
        and metal is not None
        and same_use(rough, metal)
        and (rough.channel, metal.channel) == (1, 2)
        and rough.source.bias == 0.0
        and metal.source.bias == 0.0
        and rough.source.srgb is False
        and metal.source.srgb is False
    )


def file_name(material: str, slot: str) -> str:
    """The file name of a material's made texture (characters a path would read otherwise: _)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", f"{material}_{slot}").lstrip(".") + ".png"


def drop_unused(asset) -> None:
    """Leaves out textures no material slot uses (a map replaced by a texture packed of it), the
    slots' indices renumbered. For assets whose textures only material slots use (OBJ)."""
    used = sorted({r.texture for m in asset.materials for r in m.texture_refs().values()})
    if len(used) == len(asset.textures):
        return
    new = {old: k for k, old in enumerate(used)}
    asset.textures[:] = [asset.textures[i] for i in used]
    for m in asset.materials:
        for slot, ref in m.texture_refs().items():
            setattr(m, slot, replace(ref, texture=new[ref.texture]))


def name_packed(textures: list[Texture]) -> None:
    """Names the textures suture packed last, unique among the others (a file of the input keeps
    its name: a packed texture named first took it)."""
    taken = {t.name for t in textures if not isinstance(t.make, Packed)}
    for tex in textures:
        if isinstance(tex.make, Packed):
            tex.name = unique_file(tex.name, taken)
            tex.path = Path(tex.name)
            taken.add(tex.name)


@dataclass(frozen=True)
class Packed:
    """The PNG whose channel k (R, G, B, A) is ``sources[k]``."""

    sources: tuple[Source, Source, Source, Source]

    def __call__(self) -> bytes:
        return write_png(packed_pixels(self.sources))

    def key(self) -> tuple:
        """What tells one packing from another (the same textures' channels, read alike, make
        the same texture): a dictionary key."""
        return tuple(
            (id(c.texture), c.channel, c.scale, c.bias, c.srgb) if isinstance(c, Channel) else c
            for c in self.sources
        )

    def texture(self, name: str) -> Texture:
        """The model's texture of this packing, named ``name`` (made when its bytes are read)."""
        return Texture(path=Path(name), name=name, mime_type="image/png", make=self)

    def size(self) -> tuple[int, int] | None:
        """(width, height) it will have, from its sources' headers; None when one is unreadable."""
        sizes = [texture_size(s.texture) for s in self.sources if isinstance(s, Channel)]
        if any(s is None for s in sizes):
            return None
        return max((w for w, _ in sizes), default=1), max((h for _, h in sizes), default=1)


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

    def size(self) -> tuple[int, int] | None:
        return texture_size(self.source)


def _channel(pixels: np.ndarray, k: int, decode: bool) -> np.ndarray:
    """Channel ``k`` of (H, W, C) pixels as a shader samples it: a grey image's r, g and b are its
    grey, an image without alpha has alpha 1; ``decode``: its colour channels sRGB-decoded first
    (before a mono mode combines them; alpha never)."""
    c = pixels.shape[2]
    if k == 3:
        return pixels[..., c - 1] if c in (2, 4) else np.ones(pixels.shape[:2], np.float32)
    if k < 3:
        v = pixels[..., 0] if c < 3 else pixels[..., k]
        return _srgb_to_linear(v) if decode else v
    if k > 3:
        rgb = np.repeat(pixels[..., :1], 3, axis=2) if c < 3 else pixels[..., :3]
        rgb = _srgb_to_linear(rgb) if decode else rgb
        if k == AVERAGE:
            return rgb.mean(axis=2)
        if k == LUMINANCE:
            return rgb @ np.array([0.2126, 0.7152, 0.0722], np.float32)
        return rgb.max(axis=2)


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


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
    textures = [s.texture for s in sources if isinstance(s, Channel)]
    sizes = [texture_size(t) for t in textures]
    if textures and None not in sizes:  # the limit checked before anything is decoded
        w, h = max(w for w, _ in sizes), max(h for _, h in sizes)
        current().check_pixels(w, h, "packed texture", textures[0].path)
    read: dict[int, tuple[np.ndarray, bool]] = {}  # texture -> (0..1 pixels, 8-bit)
    for s in sources:
        if isinstance(s, Channel) and id(s.texture) not in read:
            px = read_texture(s.texture, keep_8bit=True, straight_alpha=True)
            eight = px.dtype == np.uint8
            read[id(s.texture)] = (px.astype(np.float32) / 255.0 if eight else px, eight)
    h = max((p.shape[0] for p, _ in read.values()), default=1)
    w = max((p.shape[1] for p, _ in read.values()), default=1)
    out = np.empty((h, w, 4), np.uint8)
    for k, s in enumerate(sources):
        if isinstance(s, Channel):
            px, eight = read[id(s.texture)]
            auto = s.srgb is None and eight and px.shape[2] in (3, 4)
            v = _channel(px, s.channel, bool(s.srgb or auto)).astype(np.float32)
            v = _resized(v * np.float32(s.scale) + np.float32(s.bias), h, w)
        else:
            v = np.full((h, w), float(s), np.float32)
        out[..., k] = np.rint(np.clip(v, 0.0, 1.0) * 255.0).astype(np.uint8)
    return out
