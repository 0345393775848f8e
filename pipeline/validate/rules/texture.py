"""texture rules: files that are missing or unreadable, their resolution and shape, colour space
declarations, and texel density across meshes."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Ar, Sdf, Usd, UsdShade
from suture.pipeline.core.images import texture_size
from suture.pipeline.core.model import Texture
from suture.pipeline.core.png import HEAD, png_size
from suture.pipeline.validate.findings import Issue
from suture.pipeline.validate.registry import rule


@dataclass(frozen=True)
class TextureUse:
    location: str  # the shader using it (USD) or the texture's name
    name: str  # as authored
    resolved: str  # "" when it does not resolve
    declared_color_space: bool = True


def uses(s) -> list[TextureUse]:
    """Every texture the input uses: UsdUVTexture shaders' files, or the asset model's textures."""
    if "texture-uses" in s.notes:
        return s.notes["texture-uses"]
    out = []
    if s.stage is not None:
        for prim in Usd.PrimRange.Stage(s.stage, Usd.TraverseInstanceProxies()):
            shader = UsdShade.Shader(prim)
            if not shader or shader.GetIdAttr().Get() != "UsdUVTexture":
                continue
            f = shader.GetInput("file")
            ap = f.Get() if f else None
            if not isinstance(ap, Sdf.AssetPath) or not ap.path:
                continue
            cs = shader.GetInput("sourceColorSpace")
            declared = bool(cs and cs.GetAttr().HasAuthoredValue()) or f.GetAttr().HasColorSpace()
            out.append(TextureUse(str(prim.GetPath()), ap.path, ap.resolvedPath or "", declared))
    elif s.asset is not None:
        for t in s.asset.textures:
            there = t.make is not None or t.data is not None or Path(t.path).is_file()
            out.append(TextureUse(t.name, t.name, str(t.path) if there else ""))
    s.notes["texture-uses"] = out
    return out


def size_of(s, use: TextureUse) -> tuple[int, int] | None:
    """(width, height) from the file's header, None when it cannot be read."""
    sizes = s.notes.setdefault("texture-sizes", {})
    if use.resolved not in sizes:
        data = None
        if s.stage is None and s.asset is not None:
            tex = next((t for t in s.asset.textures if t.name == use.name), None)
            if tex is not None and tex.make is not None:  # made by suture: sized by its sources
                sizes[use.resolved] = texture_size(tex)
                return sizes[use.resolved]
            data = tex.data if tex is not None else None
        elif "[" in use.resolved:  # inside a .usdz package
            a = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(use.resolved))
            data = bytes(a.GetBuffer()) if a else b""
        sizes[use.resolved] = _size(Texture(Path(use.resolved), Path(use.name).name, data=data))
    return sizes[use.resolved]


def _size(tex: Texture) -> tuple[int, int] | None:
    """``texture_size``, a well-formed PNG's from its header without OpenImageIO (``png_size``:
    0.4 ms less per texture, and no OpenImageIO import where nothing else decodes one)."""
    head = tex.data
    if head is None and os.path.isfile(tex.path):  # a FIFO or a device is never opened
        try:
            with open(tex.path, "rb") as f:
                head = f.read(HEAD)
        except OSError:
            head = None
    size = png_size(head) if head is not None else None
    return size if size is not None else texture_size(tex)


def _files(s) -> dict[str, TextureUse]:
    """The resolved texture files, each once (its first use)."""
    out: dict[str, TextureUse] = {}
    for u in uses(s):
        if u.resolved:
            out.setdefault(u.resolved, u)
    return out


def _where(s, use: TextureUse) -> str:
    path = use.resolved
    return os.path.relpath(path, s.file.parent) if os.path.isabs(path) and "[" not in path else path


@rule("texture/missing", "error",
      "texture files (and an OBJ's material libraries) that do not resolve or do not exist")  # fmt: skip
def missing(s):
    libraries = s.asset.missing_libraries if s.stage is None and s.asset is not None else []
    return [Issue(f"texture file '{u.name}' does not resolve", u.location)
            for u in uses(s) if not u.resolved] + [
        Issue(f"material library '{name}' does not resolve", name) for name in libraries
    ]  # fmt: skip


@rule("texture/unreadable", "error", "texture files whose image header cannot be read")
def unreadable(s):
    return [Issue(f"cannot read the image '{u.name}'", _where(s, u))
            for u in _files(s).values() if size_of(s, u) is None]  # fmt: skip


@rule("texture/resolution", "warning",
      "textures with a side longer than max-texture-size (8192; web 4096, film 16384)")  # fmt: skip
def resolution(s):
    limit = int(s.options.value("max-texture-size"))
    out = []
    for u in _files(s).values():
        size = size_of(s, u)
        if size is not None and max(size) > limit:
            out.append(Issue(f"{size[0]}x{size[1]} exceeds {limit} texels a side", _where(s, u)))
    return out


@rule("texture/non-power-of-two", "info",
      "textures whose sides are not powers of two (a warning in the web profile)")  # fmt: skip
def non_power_of_two(s):
    out = []
    for u in _files(s).values():
        size = size_of(s, u)
        if size is not None and any(n & (n - 1) for n in size):
            out.append(Issue(f"{size[0]}x{size[1]} is not a power of two", _where(s, u)))
    return out


@rule("texture/color-space", "warning",
      "UsdUVTexture shaders declare their colour space (inputs:sourceColorSpace or the file's "
      "colorSpace)", ("usd",))  # fmt: skip
def color_space(s):
    return [Issue(f"'{u.name}' has no declared colour space", u.location)
            for u in uses(s) if not u.declared_color_space]  # fmt: skip


def _density(s, mesh, ref) -> float | None:
    """Texels per metre of a mesh's base-colour texture: sqrt(texel area / surface area)."""
    size = _size(s.asset.textures[ref.texture])
    uv = mesh.uv_sets.get(ref.uv_set)
    if size is None or uv is None:
        return None
    w = s.asset.world_matrix(mesh.node) if mesh.node >= 0 else np.eye(4)
    p = (np.c_[mesh.points, np.ones(len(mesh.points))] @ w)[:, :3][mesh.triangles]
    world = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    t = uv.corners().reshape(-1, 3, 2)
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    texels = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum() * size[0] * size[1]
    mpu = s.meters_per_unit() or 1.0
    return float(np.sqrt(texels / (world * mpu * mpu))) if world > 0 and texels > 0 else None


@rule("texture/texel-density", "warning",
      "meshes whose base-colour texels per metre differ from the asset's median by more than "
      "texel-density-ratio (4x)", needs=lambda s: s.asset is not None)  # fmt: skip
def texel_density(s):
    refs = [(m, s.asset.materials[m.material].base_color if m.material >= 0 else None)
            for m in s.asset.meshes]  # fmt: skip
    if sum(ref is not None for _, ref in refs) < 2:  # one textured mesh is its own median
        return []
    dens = {}
    for m, ref in refs:
        d = _density(s, m, ref) if ref is not None else None
        if d is not None:
            dens[m.path or m.name] = d
    if len(dens) < 2:
        return []
    median = float(np.median(list(dens.values())))
    ratio = s.options.value("texel-density-ratio")
    return [Issue(f"{d:.4g} texels per metre, {max(d / median, median / d):.3g}x the asset's median {median:.4g}", path)
            for path, d in dens.items() if max(d / median, median / d) > ratio]  # fmt: skip
