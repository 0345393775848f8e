"""Omniverse's OmniPBR MDL materials read as metallic-roughness (Omniverse and Isaac Sim assets
carry no UsdPreviewSurface). The shader's inputs name OmniPBR.mdl's parameters, their values read
through connections to the material's interface; its textures are asset-valued inputs read through
the mesh's ``st``, moved by ``texture_scale``, ``texture_rotate`` and ``texture_translate``.
A map mixes with its constant by its influence (``constant + influence * (map - constant)``), a
single-value map read as its channels' average (OmniPBR's mono mode; opacity by
``opacity_mode``); the ORM texture holds occlusion, roughness and metallic in R, G and B, as
glTF's, its occlusion (or ``ao_texture``) weighted by ``ao_to_diffuse``. Emission intensity, clear
coat, detail maps, tangent flips and projections are not read."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pxr import Usd, UsdShade
from suture.pipeline.core.channels import (
    AVERAGE,
    LUMINANCE,
    MAXIMUM,
    TextureUse,
    srgb_of,
    unit,
)
from suture.pipeline.core.model import Material, TextureRef
from suture.pipeline.core.usd_inputs import input_value, is_output, producer

_MONO = {0: 3, 1: AVERAGE, 2: LUMINANCE, 3: MAXIMUM}  # OmniPBR's mono_mode: alpha, average, ...


def is_omnipbr(shader: UsdShade.Shader) -> bool:
    """Whether an MDL surface shader is OmniPBR (OmniPBR.mdl and its variants)."""
    return _module(shader).startswith("OmniPBR")


def _module(shader: UsdShade.Shader) -> str:
    asset = shader.GetSourceAsset("mdl")
    name = asset.path.replace("\\", "/").rsplit("/", 1)[-1] if asset else ""
    return name or str(shader.GetSourceAssetSubIdentifier("mdl"))


def _attr(shader: UsdShade.Shader, name: str) -> Usd.Attribute | None:
    """The attribute whose value an input takes: its own, or the material interface input it is
    connected to (as Omniverse connects exposed parameters); None for a shader's output."""
    attr = producer(shader, name)
    return None if attr is None or is_output(attr) else attr


def _value(shader: UsdShade.Shader, name: str, default):
    v = input_value(shader, name)
    return default if v is None else v


def _transform(shader: UsdShade.Shader) -> np.ndarray:
    """texture_scale, texture_rotate (degrees) and texture_translate as a 3x3 matrix on st."""
    sx, sy = _value(shader, "texture_scale", (1.0, 1.0))
    angle = np.radians(float(_value(shader, "texture_rotate", 0.0)))
    tx, ty = _value(shader, "texture_translate", (0.0, 0.0))
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c * sx, -s * sy, tx], [s * sx, c * sy, ty], [0.0, 0.0, 1.0]])


def read_omnipbr(reader, shader: UsdShade.Shader, mat: Material) -> None:
    """Fills ``mat`` from an OmniPBR shader; ``reader`` is the stage reader (``core.usd_read``):
    ``file_texture``, ``texture_use``, ``use_ref``, ``transformed_set``, ``metal_rough``,
    ``base_with_alpha``."""
    at = TextureRef(-1, reader.transformed_set("st", _transform(shader)))

    def ref(name: str) -> TextureRef | None:
        attr = _attr(shader, name)
        index = reader.file_texture(attr) if attr is not None else None
        return None if index is None else replace(at, texture=index)

    def use(name: str, k: int | None, scale=1.0, bias=0.0) -> TextureUse | None:
        attr = _attr(shader, name)
        if attr is None:
            return None
        u = reader.texture_use(attr, at, k, srgb=srgb_of(str(attr.GetColorSpace())), shader=shader)
        if u is None or (scale, bias) == (1.0, 0.0):
            return u
        return replace(u, source=replace(u.source, scale=scale, bias=bias))

    def mixed(name: str, k: int, constant: float, influence: str) -> TextureUse | None:
        """A map mixed with its constant by its influence (None: the constant alone)."""
        w = float(np.clip(_value(shader, influence, 0.0), 0.0, 1.0))
        return use(name, k, w, constant * (1.0 - w)) if w > 0 else None

    tint = np.asarray(_value(shader, "diffuse_tint", (1.0, 1.0, 1.0)), float)
    base = use("diffuse_texture", None)
    if base is not None:  # albedo_brightness scales the texture's lookup only
        color = tint * float(_value(shader, "albedo_brightness", 1.0))
    else:
        color = np.asarray(_value(shader, "diffuse_color_constant", (0.2, 0.2, 0.2)), float) * tint
    always = _module(shader).startswith("OmniPBR_Opacity")  # opacity is that module's point
    alpha, mask = 1.0, None
    if always or _value(shader, "enable_opacity", False):
        alpha = float(_value(shader, "opacity_constant", 1.0))
        cutoff = float(_value(shader, "opacity_threshold", 0.0))
        if always or _value(shader, "enable_opacity_texture", False):
            mode = _MONO.get(int(_value(shader, "opacity_mode", 1)), AVERAGE)
            mask = use("opacity_texture", mode)
        if cutoff > 0:
            mat.alpha_mode, mat.alpha_cutoff = "MASK", cutoff
        elif mask is not None or alpha < 1.0:
            mat.alpha_mode = "BLEND"
    if mask is not None:  # glTF reads opacity from the base colour's alpha
        mat.base_color = reader.base_with_alpha(mat, base, mask)
        alpha = 1.0
    elif base is not None:
        mat.base_color = reader.use_ref(base)
    mat.base_color_factor = (*unit(color), alpha)

    ao = float(np.clip(_value(shader, "ao_to_diffuse", 0.0), 0.0, 1.0))
    rough_c = float(_value(shader, "reflection_roughness_constant", 0.5))
    metal_c = float(_value(shader, "metallic_constant", 0.0))
    rough_inf, metal_inf = "reflection_roughness_texture_influence", "metallic_texture_influence"
    orm_file = _value(shader, "ORM_texture", None)
    orm = bool(_value(shader, "enable_ORM_texture", False)) and bool(getattr(orm_file, "path", ""))
    if orm:
        rough = mixed("ORM_texture", 1, rough_c, rough_inf)
        metal = mixed("ORM_texture", 2, metal_c, metal_inf)
        occlusion = ref("ORM_texture") if ao > 0 else None
    else:
        rough = mixed("reflectionroughness_texture", AVERAGE, rough_c, rough_inf)
        metal = mixed("metallic_texture", AVERAGE, metal_c, metal_inf)
        occlusion = ref("ao_texture") if ao > 0 else None
    if occlusion is not None:  # glTF's strength: lerp(1, occlusion, strength)
        mat.occlusion = replace(occlusion, scale=ao)
    reader.metal_rough(mat, rough, metal, rough_c, metal_c)

    normal = ref("normalmap_texture")
    if normal is not None:
        mat.normal = replace(normal, scale=float(_value(shader, "bump_factor", 1.0)))
    if _value(shader, "enable_emission", False):
        mat.emissive = ref("emissive_color_texture")
        emissive = _value(shader, "emissive_color", (1.0, 0.1, 0.1))
        mat.emissive_factor = unit((1.0, 1.0, 1.0) if mat.emissive is not None else emissive)
