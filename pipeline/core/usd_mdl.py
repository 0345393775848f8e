"""Omniverse's OmniPBR MDL materials read as metallic-roughness (Omniverse and Isaac Sim assets
carry no UsdPreviewSurface). The shader's inputs name OmniPBR.mdl's parameters; its textures are
asset-valued inputs read through the mesh's ``st``, moved by ``texture_scale``, ``texture_rotate``
and ``texture_translate``. A texture map replaces its constant where its influence is at least
one half (Omniverse writes 1 with every map); the ORM texture holds occlusion, roughness and
metallic in R, G and B, as glTF's. Emission intensity, clear coat, detail maps and the other
OmniPBR parameters are not read."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pxr import UsdShade
from suture.pipeline.core.channels import Channel, TextureUse, gltf_layout
from suture.pipeline.core.model import Material, TextureRef


def is_omnipbr(shader: UsdShade.Shader) -> bool:
    """Whether an MDL surface shader is OmniPBR (OmniPBR.mdl and its variants)."""
    asset = shader.GetSourceAsset("mdl")
    name = asset.path.replace("\\", "/").rsplit("/", 1)[-1] if asset else ""
    return name.startswith("OmniPBR") or str(shader.GetSourceAssetSubIdentifier("mdl")).startswith(
        "OmniPBR"
    )


def _value(shader: UsdShade.Shader, name: str, default):
    i = shader.GetInput(name)
    v = i.Get() if i else None
    return default if v is None else v


def _transform(shader: UsdShade.Shader) -> np.ndarray:
    """texture_scale, texture_rotate (degrees) and texture_translate as a 3x3 matrix on st."""
    sx, sy = _value(shader, "texture_scale", (1.0, 1.0))
    angle = np.radians(float(_value(shader, "texture_rotate", 0.0)))
    tx, ty = _value(shader, "texture_translate", (0.0, 0.0))
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c * sx, -s * sy, tx], [s * sx, c * sy, ty], [0.0, 0.0, 1.0]])


def _unit(values) -> tuple[float, ...]:
    return tuple(float(x) for x in np.clip(np.asarray(values, float), 0.0, 1.0))


def _srgb(attr) -> bool | None:
    """An MDL texture's colour space as ``Channel.srgb`` takes it (MDL's default gamma: auto)."""
    return {"sRGB": True, "raw": False}.get(str(attr.GetColorSpace()))


def read_omnipbr(reader, shader: UsdShade.Shader, mat: Material) -> None:
    """Fills ``mat`` from an OmniPBR shader; ``reader`` is the stage reader (``core.usd_read``):
    ``file_texture``, ``texture_use``, ``use_ref``, ``transformed_set``, ``packed``."""
    at = TextureRef(-1, reader.transformed_set("st", _transform(shader)))

    def ref(name: str) -> TextureRef | None:
        i = shader.GetInput(name)
        index = reader.file_texture(i.GetAttr()) if i else None
        return None if index is None else replace(at, texture=index)

    def use(name: str, k: int | None) -> TextureUse | None:
        i = shader.GetInput(name)
        if not i:
            return None
        attr = i.GetAttr()
        return reader.texture_use(attr, at, k, srgb=_srgb(attr), shader=shader)

    tint = np.asarray(_value(shader, "diffuse_tint", (1.0, 1.0, 1.0)), float)
    tint = tint * float(_value(shader, "albedo_brightness", 1.0))
    base = use("diffuse_texture", None)
    color = (
        np.ones(3)
        if base is not None
        else np.asarray(_value(shader, "diffuse_color_constant", (0.2, 0.2, 0.2)), float)
    )
    alpha = 1.0
    mask = None
    if _value(shader, "enable_opacity", False):
        alpha = float(_value(shader, "opacity_constant", 1.0))
        cutoff = float(_value(shader, "opacity_threshold", 0.0))
        mat.alpha_mode, mat.alpha_cutoff = ("MASK", cutoff) if cutoff > 0 else ("BLEND", 0.5)
        if _value(shader, "enable_opacity_texture", False):
            mask = use("opacity_texture", 0)
    if mask is not None:  # glTF reads opacity from the base colour's alpha
        rgb = (
            tuple(Channel(base.source.texture, k) for k in range(3))
            if base is not None
            else (1.0, 1.0, 1.0)
        )
        mat.base_color = reader.packed(mat, "baseColor", (*rgb, mask.source), base, mask)
        alpha = 1.0
    elif base is not None:
        mat.base_color = reader.use_ref(base)
    mat.base_color_factor = (*_unit(color * tint), alpha)

    orm = bool(_value(shader, "enable_ORM_texture", False)) and ref("ORM_texture") is not None
    rough_map = float(_value(shader, "reflection_roughness_texture_influence", 0.0)) >= 0.5
    metal_map = float(_value(shader, "metallic_texture_influence", 0.0)) >= 0.5
    if orm:
        rough = use("ORM_texture", 1) if rough_map else None
        metal = use("ORM_texture", 2) if metal_map else None
        mat.occlusion = ref("ORM_texture")
    else:
        rough = use("reflectionroughness_texture", 0) if rough_map else None
        metal = use("metallic_texture", 0) if metal_map else None
        mat.occlusion = ref("ao_texture")
    mat.roughness_factor = (
        1.0 if rough else float(_value(shader, "reflection_roughness_constant", 0.5))
    )
    mat.metallic_factor = 1.0 if metal else float(_value(shader, "metallic_constant", 0.0))
    if gltf_layout(rough, metal):
        mat.metallic_roughness = reader.use_ref(rough)
    elif rough is not None or metal is not None:
        sources = (1.0, rough.source if rough else 1.0, metal.source if metal else 1.0, 1.0)
        mat.metallic_roughness = reader.packed(mat, "metallicRoughness", sources, rough, metal)

    normal = ref("normalmap_texture")
    if normal is not None:
        mat.normal = replace(normal, scale=float(_value(shader, "bump_factor", 1.0)))
    if _value(shader, "enable_emission", False):
        mat.emissive = ref("emissive_color_texture")
        emissive = _value(shader, "emissive_color", (1.0, 0.1, 0.1))
        mat.emissive_factor = _unit((1.0, 1.0, 1.0) if mat.emissive is not None else emissive)
