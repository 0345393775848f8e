"""MaterialX surfaces read as metallic-roughness, where a material has no UsdPreviewSurface
(Houdini's Karma and Maya's LookdevX materials): ``standard_surface`` and ``gltf_pbr``. An input
is a value, or an image node (``ND_image_*``) read through the mesh's ``st`` or the primvar a
``geompropvalue`` names, perhaps one channel of it (``ND_extract_*``), a normal through
``ND_normalmap``. Other nodes between an image and the surface (multiply, mix, ...) are not
followed: such an input takes its value, with one warning per material. standard_surface's coat,
sheen, transmission and subsurface are not read."""

from __future__ import annotations

import numpy as np
from pxr import UsdShade
from suture.pipeline.core.channels import TextureUse, same_use, unit
from suture.pipeline.core.model import Material, Sampler, TextureRef
from suture.pipeline.core.usd_inputs import input_value, is_output, producer

SURFACES = ("ND_standard_surface_surfaceshader", "ND_gltf_pbr_surfaceshader")
_ADDRESS = {"periodic": "repeat", "clamp": "clamp", "mirror": "mirror", "constant": "clamp"}
_SRGB = ("srgb_texture", "srgb", "sRGB", "g22_rec709")


def is_materialx(shader: UsdShade.Shader) -> bool:
    """Whether a ``mtlx`` surface shader is one suture reads."""
    return shader.GetIdAttr().Get() in SURFACES


class _Inputs:
    """A MaterialX surface's inputs as values or texture uses (``reader``: ``core.usd_read``)."""

    def __init__(self, reader, shader: UsdShade.Shader, mat: Material) -> None:
        self.reader, self.shader, self.mat = reader, shader, mat
        self.unread: list[str] = []

    def value(self, name: str, default):
        v = input_value(self.shader, name)
        return default if v is None else v

    def use(
        self, name: str, k: int | None, shader: UsdShade.Shader | None = None
    ) -> TextureUse | None:
        """The image behind input ``name`` (of ``shader``, else the surface's), channel ``k``
        (None: its colour); None when a value gives it (a graph suture does not follow: noted)."""
        attr = producer(shader or self.shader, name)
        if attr is None or not is_output(attr):
            return None
        node = UsdShade.Shader(attr.GetPrim())
        ident = str(node.GetIdAttr().Get() or "")
        if ident.startswith("ND_extract_"):
            index = int(self.value_of(node, "index", 0))
            return self.use("in", index, node)
        if ident.startswith("ND_normalmap"):
            return self.use("in", None, node)
        if not ident.startswith(("ND_image_", "ND_tiledimage_")):
            self.unread.append(f"{name} ({ident or node.GetPrim().GetTypeName()})")
            return None
        file = node.GetInput("file")
        if not file:
            return None
        attr = file.GetAttr()
        space = str(self.value_of(node, "filecolorspace", "") or attr.GetColorSpace() or "")
        sampler = Sampler(
            wrap_s=_ADDRESS.get(str(self.value_of(node, "uaddressmode", "periodic")), "repeat"),
            wrap_t=_ADDRESS.get(str(self.value_of(node, "vaddressmode", "periodic")), "repeat"),
        )
        ref = TextureRef(-1, self.uv_set(node), sampler)
        srgb = space in _SRGB  # MaterialX's default colour space is none (data as it is)
        return self.reader.texture_use(attr, ref, k, srgb=srgb, shader=node)

    def value_of(self, node: UsdShade.Shader, name: str, default):
        i = node.GetInput(name)
        v = i.Get() if i else None
        return default if v is None else v

    def uv_set(self, image: UsdShade.Shader) -> str:
        """The primvar an image reads: a ``geompropvalue``'s, else ``st`` (texcoord index 0)."""
        attr = producer(image, "texcoord")
        if attr is not None and is_output(attr):
            node = UsdShade.Shader(attr.GetPrim())
            if str(node.GetIdAttr().Get() or "").startswith("ND_geompropvalue"):
                return str(self.value_of(node, "geomprop", "st") or "st")
        return "st"


def read_materialx(reader, shader: UsdShade.Shader, mat: Material) -> None:
    """Fills ``mat`` from a standard_surface or gltf_pbr shader; ``reader``: the stage reader."""
    x = _Inputs(reader, shader, mat)
    gltf = shader.GetIdAttr().Get() == "ND_gltf_pbr_surfaceshader"
    names = (
        ("base_color", "metallic", "roughness", "alpha", "emissive", "normal")
        if gltf
        else (
            "base_color",
            "metalness",
            "specular_roughness",
            "opacity",
            "emission_color",
            "normal",
        )
    )
    base_n, metal_n, rough_n, alpha_n, emit_n, normal_n = names
    weight = 1.0 if gltf else float(x.value("base", 0.8))
    base = x.use(base_n, None)
    color = np.ones(3) if base is not None else np.asarray(x.value(base_n, (0.8, 0.8, 0.8)), float)
    alpha_use = x.use(alpha_n, 0)
    alpha = x.value(alpha_n, 1.0 if gltf else (1.0, 1.0, 1.0))
    alpha = float(np.mean(alpha)) if alpha_use is None else 1.0
    own_alpha = (
        base is not None
        and alpha_use is not None
        and alpha_use.channel == 3
        and same_use(base, alpha_use)
    )
    if alpha_use is not None and not own_alpha:  # glTF reads opacity from base colour's alpha
        mat.base_color = reader.base_with_alpha(mat, base, alpha_use)
    elif base is not None:
        mat.base_color = reader.use_ref(base)
    mat.base_color_factor = (*unit(color * weight), alpha)
    if gltf:
        mode = int(x.value("alpha_mode", 0))
        mat.alpha_mode = {1: "MASK", 2: "BLEND"}.get(mode, "OPAQUE")
        mat.alpha_cutoff = float(x.value("alpha_cutoff", 0.5))
    elif alpha_use is not None or alpha < 1.0:
        mat.alpha_mode = "BLEND"

    rough, metal = x.use(rough_n, 0), x.use(metal_n, 0)  # a float image reads its first channel
    rough_value = float(x.value(rough_n, 1.0 if gltf else 0.2))
    reader.metal_rough(
        mat, rough, metal, rough_value, float(x.value(metal_n, 1.0 if gltf else 0.0))
    )

    normal = x.use(normal_n, None)
    if normal is not None:
        mat.normal = reader.use_ref(normal)
    emissive = x.use(emit_n, None)
    strength = float(x.value("emissive_strength", 1.0)) if gltf else float(x.value("emission", 0.0))
    if emissive is not None and strength > 0:
        mat.emissive = reader.use_ref(emissive)
        mat.emissive_factor = unit((strength,) * 3)
    elif strength > 0:
        mat.emissive_factor = unit(np.asarray(x.value(emit_n, (1.0, 1.0, 1.0)), float) * strength)
    if gltf:
        occlusion = x.use("occlusion", 0)
        if occlusion is not None:
            mat.occlusion = reader.use_ref(occlusion)
    if x.unread:
        reader.asset.warnings.append(
            f"material {mat.name}: MaterialX nodes suture does not follow, read as the inputs' "
            f"values: {', '.join(x.unread)}"
        )
