"""Material inputs fed by texture channels that glTF's slots do not read as they are: DCCs' USD
(Blender, Maya, Substance, Omniverse) connects ``roughness`` and ``metallic`` each to its own
texture's ``outputs:r``, an opacity map to ``opacity`` and an ORM texture's G to ``occlusion``; an
MTL names ``map_Pr``, ``map_Pm`` and ``map_d`` files.
glTF reads roughness from G and metallic from B of one texture, opacity from the base colour's
alpha, occlusion from R. Before, the roughness texture became the metallic-roughness texture with
metallic factor 1: a dielectric with a roughness map came out as metal (metallic = the roughness
map's B), a separate metallic map was dropped, and an opacity map was lost; the MTL maps were
warned about and dropped."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade
from suture.pipeline import export, ingest
from suture.pipeline.core.images import read_texture
from suture.pipeline.core.read_options import ReadOptions


def _png(path: Path, pixels: np.ndarray) -> str:
    px = np.ascontiguousarray(pixels, np.uint8)
    px = px[..., None] if px.ndim == 2 else px
    spec = oiio.ImageSpec(px.shape[1], px.shape[0], px.shape[2], oiio.UINT8)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(px)
    out.close()
    return path.name


class _Material:
    """A quad bound to a UsdPreviewSurface whose inputs are textures' channels or values."""

    def __init__(self, folder: Path):
        self.path = folder / "asset.usda"
        self.st = Usd.Stage.CreateNew(str(self.path))
        UsdGeom.SetStageUpAxis(self.st, "Y")
        UsdGeom.SetStageMetersPerUnit(self.st, 1)
        self.st.SetDefaultPrim(UsdGeom.Xform.Define(self.st, "/a").GetPrim())
        m = UsdGeom.Mesh.Define(self.st, "/a/quad")
        m.CreateSubdivisionSchemeAttr("none")
        m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
        m.CreateFaceVertexCountsAttr([4])
        m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        pv.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
        self.mat = UsdShade.Material.Define(self.st, "/a/mat")
        self.surf = UsdShade.Shader.Define(self.st, "/a/mat/pbr")
        self.surf.CreateIdAttr("UsdPreviewSurface")
        self.mat.CreateSurfaceOutput().ConnectToSource(self.surf.ConnectableAPI(), "surface")
        self.reader = UsdShade.Shader.Define(self.st, "/a/mat/uv")
        self.reader.CreateIdAttr("UsdPrimvarReader_float2")
        self.reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(self.mat)
        self.textures: dict[str, UsdShade.Shader] = {}

    def texture(self, file: str, **inputs) -> UsdShade.Shader:
        if file not in self.textures:
            t = UsdShade.Shader.Define(self.st, f"/a/mat/tex{len(self.textures)}")
            t.CreateIdAttr("UsdUVTexture")
            t.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
            t.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
                self.reader.ConnectableAPI(), "result"
            )
            t.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(
                inputs.pop("color_space", "raw")
            )
            for name, v in inputs.items():
                t.CreateInput(name, Sdf.ValueTypeNames.Float4).Set(v)
            self.textures[file] = t
        return self.textures[file]

    def connect(self, name: str, file: str, channel: str, **inputs) -> None:
        kind = Sdf.ValueTypeNames.Color3f if channel == "rgb" else Sdf.ValueTypeNames.Float
        self.surf.CreateInput(name, kind).ConnectToSource(
            self.texture(file, **inputs).ConnectableAPI(), channel
        )

    def set(self, name: str, value: float) -> None:
        self.surf.CreateInput(name, Sdf.ValueTypeNames.Float).Set(value)

    def save(self) -> Path:
        self.st.Save()
        return self.path


def _glb_material(usd: Path, tmp_path: Path):
    """(material, texture pixels by slot) of the GLB exported from the USD file, read back."""
    asset = ingest.load(usd, ReadOptions())
    glb = tmp_path / "out.glb"
    export.save(asset, glb)
    back = ingest.load(glb, ReadOptions())
    mat = back.materials[0]
    pixels = {
        slot: read_texture(back.textures[ref.texture], keep_8bit=True, straight_alpha=True).astype(
            np.int64
        )
        for slot, ref in mat.texture_refs().items()
    }
    return mat, pixels, asset


def _metal_rough(mat, pixels) -> tuple[np.ndarray, np.ndarray]:
    """(metallic, roughness) a glTF viewer computes at each texel."""
    px = pixels["metallic_roughness"]
    return mat.metallic_factor * px[..., 2] / 255, mat.roughness_factor * px[..., 1] / 255


def test_a_roughness_map_with_a_metallic_value_stays_dielectric(tmp_path):
    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((8, 8), 204)), "r")
    m.set("metallic", 0.0)
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    assert np.all(metal == 0.0)
    np.testing.assert_allclose(rough, 0.8, atol=0.5 / 255)


def test_separate_roughness_and_metallic_maps_are_both_kept(tmp_path):
    m = _Material(tmp_path)
    grad = np.tile(np.arange(0, 256, 32, dtype=np.uint8), (8, 1))  # 0 .. 224 along x
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((8, 8), 51)), "r")
    m.connect("metallic", _png(tmp_path / "metal.png", grad), "r")
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(metal, grad / 255, atol=0.5 / 255)
    np.testing.assert_allclose(rough, 0.2, atol=0.5 / 255)


def test_channels_other_than_glTFs_and_scale_and_bias_are_moved_into_place(tmp_path):
    m = _Material(tmp_path)
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 51, 153, 102  # R 0.2, G 0.6, B 0.4
    name = _png(tmp_path / "rma.png", rgb)
    m.connect("roughness", name, "r", scale=(2.0, 1.0, 1.0, 1.0), bias=(0.1, 0.0, 0.0, 0.0))
    m.connect("metallic", name, "b")
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.2 * 2 + 0.1, atol=1 / 255)
    np.testing.assert_allclose(metal, 0.4, atol=0.5 / 255)


def test_a_texture_in_glTFs_layout_is_used_as_it_is(tmp_path):
    m = _Material(tmp_path)
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 1], rgb[..., 2] = 153, 255
    name = _png(tmp_path / "orm.png", rgb)
    m.connect("roughness", name, "g", scale=(1.0, 0.5, 0.25, 1.0))
    m.connect("metallic", name, "b", scale=(1.0, 0.5, 0.25, 1.0))
    asset = ingest.load(m.save(), ReadOptions())
    mat = asset.materials[0]
    assert asset.textures[mat.metallic_roughness.texture].path == tmp_path / "orm.png"
    assert (mat.roughness_factor, mat.metallic_factor) == (0.5, 0.25)
    assert [t.name for t in asset.textures] == ["orm.png"]


def test_maps_of_different_sizes_are_packed_at_the_largest(tmp_path):
    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((16, 8), 128)), "r")
    m.connect("metallic", _png(tmp_path / "metal.png", np.full((4, 4), 255)), "r")
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    assert pixels["metallic_roughness"].shape[:2] == (16, 8)
    metal, rough = _metal_rough(mat, pixels)
    assert np.all(metal == 1.0) and np.all(rough == 128 / 255)


def test_an_opacity_map_becomes_the_base_colours_alpha(tmp_path):
    m = _Material(tmp_path)
    color = np.zeros((8, 8, 3), np.uint8)
    color[..., 0] = 200
    mask = np.zeros((8, 8), np.uint8)
    mask[:, 4:] = 255  # a leaf cut-out: the right half shows
    m.connect("diffuseColor", _png(tmp_path / "leaf.png", color), "rgb", color_space="sRGB")
    m.connect("opacity", _png(tmp_path / "leaf_mask.png", mask), "r")
    m.set("opacityThreshold", 0.5)
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    base = pixels["base_color"]
    assert mat.alpha_mode == "MASK" and mat.alpha_cutoff == 0.5
    assert np.all(base[..., 3] == mask) and np.all(base[..., 0] == 200)
    assert mat.base_color_factor[3] == 1.0


def test_opacity_from_the_base_textures_own_alpha_keeps_that_texture(tmp_path):
    m = _Material(tmp_path)
    rgba = np.full((4, 4, 4), 255, np.uint8)
    rgba[..., 3] = 0
    name = _png(tmp_path / "rgba.png", rgba)
    m.connect("diffuseColor", name, "rgb", color_space="sRGB")
    m.connect("opacity", name, "a")
    asset = ingest.load(m.save(), ReadOptions())
    mat = asset.materials[0]
    assert asset.textures[mat.base_color.texture].path == tmp_path / "rgba.png"
    assert mat.alpha_mode == "BLEND"


def test_occlusion_from_another_channel_is_moved_to_red(tmp_path):
    m = _Material(tmp_path)
    orm = np.zeros((4, 4, 3), np.uint8)
    orm[..., 1] = 77
    m.connect("occlusion", _png(tmp_path / "orm.png", orm), "g")
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    assert np.all(pixels["occlusion"][..., 0] == 77)


def test_a_missing_map_reads_its_fallback_and_leaves_no_texture_behind(tmp_path, run):
    """It kept the roughness map as the metallic-roughness texture with metallic factor 1 (metal
    again), and the missing map stayed in the asset, so a .usdz export refused it."""
    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((4, 4), 204)), "r")
    m.connect("metallic", "gone.png", "r")
    usd = m.save()
    asset = ingest.load(usd, ReadOptions(allow_missing=True))
    assert [t.name for t in asset.textures] == ["mat_metallicRoughness.png"]
    assert any("takes 0 where a missing texture's channel would be" in w for w in asset.warnings)
    glb = tmp_path / "o.glb"
    assert run("export", usd, "-o", glb, "--allow-missing").code == 0
    back = ingest.load(glb, ReadOptions())
    mat = back.materials[0]
    px = read_texture(back.textures[mat.metallic_roughness.texture], keep_8bit=True)
    metal, rough = _metal_rough(mat, {"metallic_roughness": px.astype(np.int64)})
    assert np.all(metal == 0.0) and np.allclose(rough, 0.8, atol=0.5 / 255)
    assert run("export", usd, "-o", tmp_path / "o.usdz", "--allow-missing").code == 0


def test_made_textures_take_their_names_last_and_as_file_names(tmp_path):
    """A made texture took the name of a file of the input (which became NAME_1.png), and a
    material name with a slash made a path."""
    m = _Material(tmp_path)
    m.st.GetPrimAtPath("/a/mat").SetCustomDataByKey("suture:name", "x")
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((4, 4), 204)), "r")
    m.set("metallic", 0.0)
    m.connect("diffuseColor", _png(tmp_path / "mat_metallicRoughness.png", np.zeros((4, 4, 3))),
              "rgb")  # fmt: skip
    asset = ingest.load(m.save(), ReadOptions())
    names = sorted(t.name for t in asset.textures)
    assert names == ["mat_metallicRoughness.png", "mat_metallicRoughness_1.png"]
    mat = asset.materials[0]
    assert asset.textures[mat.base_color.texture].path == tmp_path / "mat_metallicRoughness.png"
    from suture.pipeline.core.channels import file_name

    assert file_name("a/b:c*?", "baseColor") == "a_b_c___baseColor.png"
    assert file_name("back\\slash", "occlusion") == "back_slash_occlusion.png"


def test_factors_of_two_shaders_on_one_orm_file_are_each_their_own(tmp_path):
    m = _Material(tmp_path)
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 1], rgb[..., 2] = 255, 255
    _png(tmp_path / "orm.png", rgb)
    a = UsdShade.Shader.Define(m.st, "/a/mat/A")
    b = UsdShade.Shader.Define(m.st, "/a/mat/B")
    for t, scale in ((a, 0.5), (b, 0.25)):
        t.CreateIdAttr("UsdUVTexture")
        t.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("orm.png")
        t.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            m.reader.ConnectableAPI(), "result"
        )
        t.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
        t.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((1.0, scale, scale, 1.0))
    m.surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).ConnectToSource(
        a.ConnectableAPI(), "g"
    )
    m.surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).ConnectToSource(
        b.ConnectableAPI(), "b"
    )
    asset = ingest.load(m.save(), ReadOptions())
    mat = asset.materials[0]
    assert (mat.roughness_factor, mat.metallic_factor) == (0.5, 0.25)
    assert [t.name for t in asset.textures] == ["orm.png"]


def test_occlusion_scale_applies_whatever_the_channel(tmp_path):
    for channel in ("r", "g"):
        (tmp_path / channel).mkdir()
        m = _Material(tmp_path / channel)
        _png(tmp_path / channel / "ao.png", np.full((4, 4, 3), 200, np.uint8))
        m.connect("occlusion", "ao.png", channel, scale=(0.5, 0.5, 0.5, 1.0))
        mat, pixels, _ = _glb_material(m.save(), tmp_path / channel)
        assert np.all(pixels["occlusion"][..., 0] == 100), channel


def test_an_alpha_channel_is_never_decoded_and_auto_decodes_rgb_data(tmp_path):
    m = _Material(tmp_path)
    rgba = np.full((4, 4, 4), 128, np.uint8)
    _png(tmp_path / "rgba.png", rgba[..., :3])
    m.connect("roughness", "rgba.png", "r", color_space="auto")
    m.set("metallic", 0.0)
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    _, rough = _metal_rough(mat, pixels)  # auto: an 8-bit 3-channel image is sRGB
    np.testing.assert_allclose(rough, ((128 / 255 + 0.055) / 1.055) ** 2.4, atol=0.5 / 255)
    from suture.pipeline.core.channels import Channel, packed_pixels
    from suture.pipeline.core.model import Texture

    write = tmp_path / "a.png"
    spec = oiio.ImageSpec(4, 4, 4, oiio.UINT8)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    out = oiio.ImageOutput.create(str(write))
    out.open(str(write), spec)
    out.write_image(rgba)
    out.close()
    tex = Texture(write, "a.png")
    px = packed_pixels((1.0, 1.0, 1.0, Channel(tex, 3, srgb=True)))
    assert np.all(px[..., 3] == 128)


def test_the_packed_texture_is_made_once_per_sources_and_byte_identical(tmp_path):
    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((8, 8), 204)), "r")
    m.set("metallic", 0.0)
    usd = m.save()
    a, b = ingest.load(usd, ReadOptions()), ingest.load(usd, ReadOptions())
    ta = a.textures[a.materials[0].metallic_roughness.texture]
    tb = b.textures[b.materials[0].metallic_roughness.texture]
    assert ta.name == "mat_metallicRoughness.png"
    assert ta.data == tb.data and ta.data.startswith(b"\x89PNG")


@pytest.mark.parametrize("color_space", ["sRGB", "raw"])
def test_an_srgb_tagged_data_map_is_decoded_before_packing(tmp_path, color_space):
    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "r.png", np.full((4, 4), 128)), "r",
              color_space=color_space)  # fmt: skip
    m.set("metallic", 0.0)
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    _, rough = _metal_rough(mat, pixels)
    want = ((128 / 255 + 0.055) / 1.055) ** 2.4 if color_space == "sRGB" else 128 / 255
    np.testing.assert_allclose(rough, want, atol=0.5 / 255)


def _obj(tmp_path: Path, mtl: str) -> Path:
    (tmp_path / "m.mtl").write_text("newmtl m\nKd 1 1 1\nPr 0.5\nPm 0.5\n" + mtl)
    obj = tmp_path / "a.obj"
    obj.write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n"
    )
    return obj


def test_mtl_roughness_and_metallic_maps_are_packed(tmp_path):
    _png(tmp_path / "r.png", np.full((4, 4), 51))
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 2] = 255
    _png(tmp_path / "m.png", rgb)
    obj = _obj(tmp_path, "map_Pr r.png\nmap_Pm -imfchan b m.png\n")
    mat, pixels, asset = _glb_material(obj, tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.2, atol=0.5 / 255)
    assert np.all(metal == 1.0)
    assert not any("map_Pr" in w or "map_Pm" in w for w in asset.warnings)


def test_mtl_opacity_map_becomes_the_base_colours_alpha(tmp_path):
    color = np.zeros((4, 4, 3), np.uint8)
    color[..., 1] = 90
    _png(tmp_path / "kd.png", color)
    mask = np.zeros((4, 4), np.uint8)
    mask[2:] = 255
    _png(tmp_path / "d.png", mask)
    mat, pixels, _ = _glb_material(_obj(tmp_path, "map_Kd kd.png\nmap_d d.png\n"), tmp_path)
    assert mat.alpha_mode == "BLEND"
    assert np.all(pixels["base_color"][..., 3] == mask)
    assert np.all(pixels["base_color"][..., 1] == 90)


def test_mtl_map_d_naming_the_base_texture_reads_its_alpha(tmp_path):
    _png(tmp_path / "kd.png", np.full((4, 4, 3), 90, np.uint8))
    asset = ingest.load(_obj(tmp_path, "map_Kd kd.png\nmap_d kd.png\n"), ReadOptions())
    (mat,) = asset.materials
    assert asset.textures[mat.base_color.texture].name == "kd.png"
    assert mat.alpha_mode == "BLEND"


MDL_AND_MATERIALX = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{
    def Mesh "tri" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/Omni>
    }
    def Scope "Looks"
    {
        def Material "Omni"
        {
            token outputs:mdl:surface.connect = </World/Looks/Omni/Shader.outputs:out>
            def Shader "Shader"
            {
                uniform token info:implementationSource = "sourceAsset"
                uniform asset info:mdl:sourceAsset = @OmniSurface.mdl@
                uniform token info:mdl:sourceAsset:subIdentifier = "OmniSurface"
                token outputs:out
            }
        }
        def Material "X"
        {
            token outputs:mtlx:surface.connect = </World/Looks/X/ss.outputs:out>
            def Shader "ss"
            {
                uniform token info:id = "ND_open_pbr_surface_surfaceshader"
                token outputs:out
            }
        }
    }
}
"""


def test_materials_without_a_preview_surface_are_named_in_a_warning(tmp_path, run):
    """Omniverse's other MDL materials and MaterialX surfaces other than standard_surface and
    gltf_pbr read as the default grey, silently."""
    p = tmp_path / "omni.usda"
    p.write_text(MDL_AND_MATERIALX)
    r = run("inspect", p)
    assert r.code == 0
    assert (
        "1 material(s) without a UsdPreviewSurface (MDL OmniSurface.mdl), read as the default "
        "material: /World/Looks/Omni" in r.err
    )
    assert "(mtlx shader ND_open_pbr_surface_surfaceshader)" in r.err


def _quad_stage(path: Path, material: str, body: str) -> Path:
    """A textured quad bound to the material ``/World/Looks/<material>``, whose USDA ``body`` (its
    outputs and shaders) is given."""
    quad = (
        MDL_AND_MATERIALX.split('def Scope "Looks"')[0]
        .replace(
            "int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n"
            "        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]",
            "int[] faceVertexCounts = [4]\n        int[] faceVertexIndices = [0, 1, 2, 3]\n"
            "        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]\n"
            "        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] "
            '(interpolation = "vertex")',
        )
        .replace("</World/Looks/Omni>", f"</World/Looks/{material}>")
    )
    path.write_text(
        quad + f'    def Scope "Looks"\n    {{\n        def Material "{material}"\n        {{\n'
        f"{body}        }}\n    }}\n}}\n"
    )
    return path


def _omnipbr(tmp_path: Path, inputs: str) -> Path:
    """A quad bound to an OmniPBR material with ``inputs`` (USDA lines), as Omniverse writes it."""
    return _quad_stage(
        tmp_path / "omni.usda",
        "Omni",
        f"""\
            token outputs:mdl:surface.connect = </World/Looks/Omni/Shader.outputs:out>
            def Shader "Shader"
            {{
                uniform token info:implementationSource = "sourceAsset"
                uniform asset info:mdl:sourceAsset = @OmniPBR.mdl@
                uniform token info:mdl:sourceAsset:subIdentifier = "OmniPBR"
{inputs}
                token outputs:out
            }}
""",
    )


def test_omnipbr_with_an_orm_texture_is_read_as_metallic_roughness(tmp_path):
    """Omniverse and Isaac Sim assets carry OmniPBR MDL materials only: read as the default grey."""
    _png(tmp_path / "albedo.png", np.full((4, 4, 3), 180, np.uint8))
    orm = np.zeros((4, 4, 3), np.uint8)
    orm[..., 0], orm[..., 1], orm[..., 2] = 255, 128, 64
    _png(tmp_path / "orm.png", orm)
    _png(tmp_path / "normal.png", np.full((4, 4, 3), 128, np.uint8))
    usd = _omnipbr(
        tmp_path,
        """
                asset inputs:diffuse_texture = @albedo.png@ (colorSpace = "sRGB")
                color3f inputs:diffuse_tint = (1, 0.5, 0.5)
                bool inputs:enable_ORM_texture = 1
                asset inputs:ORM_texture = @orm.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_texture_influence = 1
                float inputs:metallic_texture_influence = 1
                asset inputs:normalmap_texture = @normal.png@ (colorSpace = "raw")
                float inputs:bump_factor = 0.5
                float inputs:ao_to_diffuse = 0.75""",
    )
    asset = ingest.load(usd, ReadOptions())
    assert not asset.warnings
    mat = asset.materials[0]
    name = {slot: asset.textures[r.texture].name for slot, r in mat.texture_refs().items()}
    assert name == {"base_color": "albedo.png", "metallic_roughness": "orm.png",
                    "occlusion": "orm.png", "normal": "normal.png"}  # fmt: skip
    assert mat.base_color_factor == (1.0, 0.5, 0.5, 1.0)
    assert (mat.roughness_factor, mat.metallic_factor, mat.normal.scale) == (1.0, 1.0, 0.5)
    assert mat.occlusion.scale == 0.75  # ao_to_diffuse: glTF's occlusion strength


def test_omnipbr_maps_and_constants_are_packed_and_scaled(tmp_path):
    _png(tmp_path / "rough.png", np.full((4, 4), 51, np.uint8))
    mask = np.zeros((4, 4), np.uint8)
    mask[:2] = 255
    _png(tmp_path / "mask.png", mask)
    usd = _omnipbr(
        tmp_path,
        """
                color3f inputs:diffuse_color_constant = (0.2, 0.4, 0.6)
                asset inputs:reflectionroughness_texture = @rough.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_texture_influence = 1
                float inputs:metallic_constant = 0.25
                bool inputs:enable_opacity = 1
                bool inputs:enable_opacity_texture = 1
                asset inputs:opacity_texture = @mask.png@ (colorSpace = "raw")
                float inputs:opacity_threshold = 0.5
                float2 inputs:texture_scale = (2, 2)""",
    )
    mat, pixels, asset = _glb_material(usd, tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.2, atol=0.5 / 255)
    np.testing.assert_allclose(metal, 0.25, atol=1e-6)
    assert mat.alpha_mode == "MASK" and mat.alpha_cutoff == 0.5
    assert np.all(pixels["base_color"][..., 3] == mask)
    np.testing.assert_allclose(mat.base_color_factor, (0.2, 0.4, 0.6, 1.0), atol=1e-6)
    read = asset.materials[0].base_color.uv_set
    assert float(asset.meshes[0].uv_sets[read].values.max()) == 2.0  # texture_scale (2, 2)


def test_obj_to_obj_keeps_roughness_and_metallic_maps(tmp_path, run):
    """The OBJ export wrote only Pr 1 / Pm 1 (the factors of a packed texture): a fully rough
    metal."""
    _png(tmp_path / "r.png", np.full((4, 4), 51))
    _png(tmp_path / "m.png", np.full((4, 4), 0))
    obj = _obj(tmp_path, "map_Pr r.png\nmap_Pm m.png\n")
    out = tmp_path / "o" / "a.obj"
    out.parent.mkdir()
    assert run("export", obj, "-o", out).code == 0
    mtl = (out.parent / "a.mtl").read_text()
    assert "map_Pr -imfchan g m_metallicRoughness.png" in mtl
    mat, pixels, _ = _glb_material(out, tmp_path)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.2, atol=0.5 / 255)
    assert np.all(metal == 0.0)
    assert sorted(p.name for p in out.parent.glob("*.png")) == ["m_metallicRoughness.png"]


def test_obj_packed_names_avoid_later_libraries_and_odd_characters(tmp_path, run):
    """A later library's own m_metallicRoughness.png and the packed texture were one file; a
    material name with a slash made ingest fail with exit 4."""
    _png(tmp_path / "r.png", np.full((4, 4), 51))
    _png(tmp_path / "m_metallicRoughness.png", np.full((4, 4, 3), (255, 0, 0), np.uint8))
    (tmp_path / "a.mtl").write_text("newmtl m\nmap_Pr r.png\nnewmtl a/b:c*?\nmap_Pr r.png\n")
    (tmp_path / "b.mtl").write_text("newmtl red\nmap_Kd m_metallicRoughness.png\n")
    (tmp_path / "a.obj").write_text(
        "mtllib a.mtl\nmtllib b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
        "usemtl m\nf 1/1 2/2 3/3\nusemtl a/b:c*?\nf 1/1 3/3 2/2\nusemtl red\nf 2/2 1/1 3/3\n"
    )
    asset = ingest.load(tmp_path / "a.obj", ReadOptions())
    names = {t.name for t in asset.textures}
    assert names == {"m_metallicRoughness.png", "m_metallicRoughness_1.png"}
    red = next(m for m in asset.materials if m.name == "red")
    assert asset.textures[red.base_color.texture].path == tmp_path / "m_metallicRoughness.png"
    r = run("ingest", tmp_path / "a.obj", "-o", tmp_path / "out")
    assert r.code == 0, r.err
    assert len(list((tmp_path / "out" / "textures").glob("*.png"))) == 2


def test_the_renderer_reads_the_albedo_of_a_packed_opacity_map_unpremultiplied(tmp_path, run):
    """OpenImageIO premultiplies colour by alpha on reading: where the opacity map said 0.25, the
    rendered albedo was a quarter of the texture's."""
    m = _Material(tmp_path)
    m.connect("diffuseColor", _png(tmp_path / "c.png", np.full((4, 4, 3), 200, np.uint8)), "rgb",
              color_space="sRGB")  # fmt: skip
    m.connect("opacity", _png(tmp_path / "o.png", np.full((4, 4), 64, np.uint8)), "r")
    out = tmp_path / "albedo.exr"
    r = run("render", m.save(), "-o", out, "--aov", "albedo", "--view", "front", "--width", "8",
            "--height", "8", "--shadow-samples", "0", "--ao-samples", "0")  # fmt: skip
    assert r.code == 0, r.err
    from suture.pipeline.core.images import read_image

    centre = read_image(out)[4, 4, :3]
    np.testing.assert_allclose(centre, ((200 / 255 + 0.055) / 1.055) ** 2.4, atol=2e-3)


def test_a_packed_textures_size_is_known_without_making_it(tmp_path, run):
    """inspect (and validate's size rules) made every packed texture to read its size: two 4096²
    maps took 16 s and 578 MB."""
    from suture.pipeline.core.images import texture_size

    m = _Material(tmp_path)
    m.connect("roughness", _png(tmp_path / "rough.png", np.full((16, 8), 204)), "r")
    m.connect("metallic", _png(tmp_path / "metal.png", np.full((4, 32), 0)), "r")
    asset = ingest.load(m.save(), ReadOptions())
    tex = asset.textures[asset.materials[0].metallic_roughness.texture]
    assert texture_size(tex) == (32, 16)
    assert tex.__dict__["_data"] is None  # not made
    assert len(tex.data) > 0 and texture_size(tex) == (32, 16)
    r = run("inspect", tmp_path / "asset.usda")
    assert r.code == 0 and "mat_metallicRoughness.png" in r.out


def _materialx(tmp_path: Path, surface: str, inputs: str, nodes: str = "") -> Path:
    """A quad bound to a MaterialX material: a ``surface`` shader with ``inputs`` (USDA lines)
    and the shader ``nodes`` beside it, as Houdini's Karma and Maya's LookdevX write them."""
    return _quad_stage(
        tmp_path / "mtlx.usda",
        "M",
        f"""\
            token outputs:mtlx:surface.connect = </World/Looks/M/surf.outputs:out>
            def Shader "surf"
            {{
                uniform token info:id = "{surface}"
{inputs}
                token outputs:out
            }}
{nodes}""",
    )


IMAGE = """            def Shader "{name}"
            {{
                uniform token info:id = "ND_image_{kind}"
                asset inputs:file = @{file}@
                string inputs:filecolorspace = "{space}"
                float2 inputs:texcoord.connect = </World/Looks/M/uv.outputs:out>
                {out} outputs:out
            }}
"""
UV = """            def Shader "uv"
            {
                uniform token info:id = "ND_geompropvalue_vector2"
                string inputs:geomprop = "st"
                float2 outputs:out
            }
"""


def test_standard_surface_images_are_read_and_packed(tmp_path):
    """Houdini's and Maya's MaterialX-only materials read as the default grey."""
    _png(tmp_path / "base.png", np.full((4, 4, 3), 180, np.uint8))
    _png(tmp_path / "rough.png", np.full((4, 4), 51, np.uint8))
    inputs = """                float inputs:base = 1
                color3f inputs:base_color.connect = </World/Looks/M/base.outputs:out>
                float inputs:specular_roughness.connect = </World/Looks/M/rough.outputs:out>
                float inputs:metalness = 0"""
    nodes = (
        IMAGE.format(
            name="base", kind="color3", out="color3f", file="base.png", space="srgb_texture"
        )
        + IMAGE.format(name="rough", kind="float", out="float", file="rough.png", space="raw")
        + UV
    )
    usd = _materialx(tmp_path, "ND_standard_surface_surfaceshader", inputs, nodes)
    mat, pixels, asset = _glb_material(usd, tmp_path)
    assert not asset.warnings, asset.warnings
    assert np.all(pixels["base_color"][..., 0] == 180)
    metal, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.2, atol=0.5 / 255)
    assert np.all(metal == 0.0)
    assert mat.base_color_factor == (1.0, 1.0, 1.0, 1.0)


def test_gltf_pbr_with_extracted_orm_channels_uses_the_texture_as_it_is(tmp_path):
    orm = np.zeros((4, 4, 3), np.uint8)
    orm[..., 0], orm[..., 1], orm[..., 2] = 255, 128, 64
    _png(tmp_path / "orm.png", orm)
    extract = """            def Shader "{name}"
            {{
                uniform token info:id = "ND_extract_color3"
                color3f inputs:in.connect = </World/Looks/M/orm.outputs:out>
                int inputs:index = {index}
                float outputs:out
            }}
"""
    inputs = """                float inputs:roughness.connect = </World/Looks/M/r.outputs:out>
                float inputs:metallic.connect = </World/Looks/M/m.outputs:out>
                color3f inputs:base_color = (0.5, 0.25, 1)"""
    nodes = (
        IMAGE.format(name="orm", kind="color3", out="color3f", file="orm.png", space="raw")
        + extract.format(name="r", index=1)
        + extract.format(name="m", index=2)
        + UV
    )
    usd = _materialx(tmp_path, "ND_gltf_pbr_surfaceshader", inputs, nodes)
    asset = ingest.load(usd, ReadOptions())
    mat = asset.materials[0]
    assert [t.name for t in asset.textures] == ["orm.png"]
    assert asset.textures[mat.metallic_roughness.texture].name == "orm.png"
    assert mat.base_color_factor == (0.5, 0.25, 1.0, 1.0) and mat.base_color is None


def test_a_materialx_node_suture_does_not_follow_is_named(tmp_path):
    inputs = "                color3f inputs:base_color.connect = </World/Looks/M/mul.outputs:out>"
    nodes = """            def Shader "mul"
            {
                uniform token info:id = "ND_multiply_color3"
                color3f outputs:out
            }
"""
    usd = _materialx(tmp_path, "ND_standard_surface_surfaceshader", inputs, nodes)
    asset = ingest.load(usd, ReadOptions())
    assert (
        "material M: MaterialX nodes suture does not follow, read as the inputs' values: "
        "base_color (ND_multiply_color3)" in asset.warnings
    )
    np.testing.assert_allclose(asset.materials[0].base_color_factor, (0.64, 0.64, 0.64, 1.0))


def _coloured(tmp_path: Path, material: str) -> Path:
    """A quad with a displayColor of 0.5 grey, bound to a material ``material`` ("none": none;
    "value": a red UsdPreviewSurface; "reader": one whose diffuseColor reads displayColor)."""
    m = _Material(tmp_path)
    quad = UsdGeom.Mesh(m.st.GetPrimAtPath("/a/quad"))
    quad.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([(0.5, 0.5, 0.5)])
    if material == "none":
        UsdShade.MaterialBindingAPI(quad.GetPrim()).UnbindAllBindings()
    elif material == "value":
        m.surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((1.0, 0.0, 0.0))
    else:
        rd = UsdShade.Shader.Define(m.st, "/a/mat/colour")
        rd.CreateIdAttr("UsdPrimvarReader_float3")
        rd.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
        m.surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
            rd.ConnectableAPI(), "result"
        )
    return m.save()


def _exported(asset, tmp_path: Path):
    glb = tmp_path / "c.glb"
    export.save(asset, glb, export.WriteOptions(force=True))
    return ingest.load(glb, ReadOptions())


def test_a_display_color_under_a_material_is_not_exported_as_vertex_colours(tmp_path, run):
    """Houdini, Omniverse and Maya write displayColor beside a material as a viewport colour; USD
    renderers draw the material. As glTF's COLOR_0 it multiplied the material: red came out dark
    red, a texture half as bright."""
    usd = _coloured(tmp_path, "value")
    asset = ingest.load(usd, ReadOptions())
    (mesh,) = asset.meshes
    assert mesh.colors is None and mesh.display_colors is not None
    assert any("displayColor their material's colour overrides" in w for w in asset.warnings)
    assert _exported(asset, tmp_path).meshes[0].colors is None
    out = tmp_path / "out"  # the asset folder keeps it, as a viewport colour again
    assert run("ingest", usd, "-o", out).code == 0
    st = Usd.Stage.Open(str(out / "asset.usda"))
    mesh_prim = next(p for p in st.Traverse() if p.IsA(UsdGeom.Mesh))
    pv = UsdGeom.PrimvarsAPI(mesh_prim).GetPrimvar("displayColor")
    assert pv and not pv.GetAttr().GetCustomDataByKey("suture:vertexColors")
    assert ingest.load(out, ReadOptions()).meshes[0].colors is None


def test_a_display_color_is_vertex_colour_without_a_material_or_when_the_material_reads_it(
    tmp_path,
):
    for material in ("none", "reader"):
        (tmp_path / material).mkdir()
        asset = ingest.load(_coloured(tmp_path / material, material), ReadOptions())
        (mesh,) = asset.meshes
        assert mesh.colors is not None and np.allclose(mesh.colors.values[:, :3], 0.5), material
        if material == "reader":
            assert asset.materials[0].base_color_factor[:3] == (1.0, 1.0, 1.0)
        back = _exported(asset, tmp_path / material)
        assert back.meshes[0].colors is not None


def test_gltf_vertex_colours_with_a_material_come_back_through_usd(tmp_path, run):
    from suture.pipeline.core.model import Asset, Indexed, Material, Mesh

    mesh = Mesh(name="t", points=np.eye(3), triangles=np.array([[0, 1, 2]], np.int32), material=0)
    mesh.colors = Indexed(np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]], np.float32),
                          np.array([0, 1, 2], np.int32))  # fmt: skip
    glb = tmp_path / "v.glb"
    export.save(Asset(name="v", meshes=[mesh], materials=[Material(name="m")]), glb)
    out = tmp_path / "out"
    assert run("ingest", glb, "-o", out).code == 0
    back = ingest.load(out, ReadOptions())
    assert back.meshes[0].colors is not None
    assert np.allclose(back.meshes[0].colors.corners()[:, 0], [1, 0, 0])


def test_a_missing_texture_used_by_two_inputs_is_warned_about_once(tmp_path):
    usd = _omnipbr(
        tmp_path,
        """
                bool inputs:enable_ORM_texture = 1
                asset inputs:ORM_texture = @orm.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_texture_influence = 1
                float inputs:metallic_texture_influence = 1""",
    )
    asset = ingest.load(usd, ReadOptions(allow_missing=True))
    assert sum("missing texture file 'orm.png'" in w for w in asset.warnings) == 1


def test_omnipbr_as_omniverse_connects_and_mixes_it(tmp_path):
    """Inputs connected to the material's interface were read as their defaults; a map's
    influence was a switch at one half; opacity_mode and OmniPBR_Opacity.mdl were not read;
    albedo_brightness scaled a constant colour."""
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 0, 102, 204  # average 0.4
    _png(tmp_path / "rough.png", rgb)
    rgba = np.full((4, 4, 4), 255, np.uint8)
    rgba[:2, ..., 3] = 0
    path = tmp_path / "cut.png"
    spec = oiio.ImageSpec(4, 4, 4, oiio.UINT8)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(rgba)
    out.close()
    usd = _omnipbr(
        tmp_path,
        """
                color3f inputs:diffuse_color_constant.connect = </World/Looks/Omni.inputs:colour>
                float inputs:albedo_brightness = 0.5
                asset inputs:reflectionroughness_texture = @rough.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_texture_influence = 0.5
                float inputs:reflection_roughness_constant = 0.8
                bool inputs:enable_opacity_texture = 1
                asset inputs:opacity_texture = @cut.png@ (colorSpace = "raw")
                int inputs:opacity_mode = 0""",
    ).read_text()
    usd = usd.replace("@OmniPBR.mdl@", "@OmniPBR_Opacity.mdl@").replace(
        "token outputs:mdl:surface.connect",
        "color3f inputs:colour = (1, 0, 0)\n            token outputs:mdl:surface.connect",
    )
    (tmp_path / "omni.usda").write_text(usd)
    mat, pixels, _ = _glb_material(tmp_path / "omni.usda", tmp_path)
    np.testing.assert_allclose(mat.base_color_factor, (1.0, 0.0, 0.0, 1.0))  # no brightness
    _, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 0.8 + 0.5 * (0.4 - 0.8), atol=1 / 255)
    assert mat.alpha_mode == "BLEND"
    assert np.all(pixels["base_color"][..., 3] == rgba[..., 3])  # opacity_mode 0: alpha


def test_obj_export_bakes_the_factors_into_the_maps(tmp_path, run):
    """An MTL's map_Pr gives the value alone, so factors written beside it were lost: glTF's
    (roughness, metallic) (0.392, 0.25) came back (0.784, 1.0)."""
    from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Texture, TextureRef

    orm = np.zeros((4, 4, 3), np.uint8)
    orm[..., 1], orm[..., 2] = 200, 255
    _png(tmp_path / "orm.png", orm)
    tri = np.array([[0, 1, 2]], np.int32)
    mesh = Mesh(name="t", points=np.eye(3), triangles=tri, material=0,
                uv_sets={"st": Indexed(np.array([[0, 0], [1, 0], [0, 1]], float), tri.reshape(-1))})  # fmt: skip
    mat = Material(name="m", roughness_factor=0.5, metallic_factor=0.25,
                   metallic_roughness=TextureRef(0, "st"))  # fmt: skip
    glb = tmp_path / "a.glb"
    export.save(Asset(name="a", meshes=[mesh], materials=[mat], textures=[Texture(tmp_path / "orm.png", "orm.png")]), glb)  # fmt: skip
    out = tmp_path / "o" / "a.obj"
    out.parent.mkdir()
    assert run("export", glb, "-o", out).code == 0
    assert "Pr 1\nPm 1\n" in (out.parent / "a.mtl").read_text()
    back, pixels, _ = _glb_material(out, tmp_path)
    metal, rough = _metal_rough(back, pixels)
    np.testing.assert_allclose(rough, 0.5 * 200 / 255, atol=1 / 255)
    np.testing.assert_allclose(metal, 0.25, atol=1 / 255)


def test_a_suture_asset_written_before_the_mark_keeps_its_vertex_colours(tmp_path, run):
    """An OBJ's colours and material, ingested before displayColors were marked: every glTF export,
    render and view of such an asset dropped its COLOR_0."""
    (tmp_path / "m.mtl").write_text("newmtl m\nKd 1 0 0\n")
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nusemtl m\nf 1 2 3\n"
    )
    out = tmp_path / "out"
    assert run("ingest", tmp_path / "a.obj", "-o", out).code == 0
    assert ingest.load(out, ReadOptions()).meshes[0].colors is not None  # marked
    for layer in out.glob("*.usd*"):  # as written before the mark
        st = Usd.Stage.Open(str(layer))
        for prim in st.Traverse():
            prim.ClearCustomDataByKey("suture:vertexColorsMarked")
            pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
            if pv:
                pv.GetAttr().ClearCustomDataByKey("suture:vertexColors")
        st.GetRootLayer().Save()
    assert ingest.load(out, ReadOptions()).meshes[0].colors is not None


def test_an_unbound_mesh_all_of_whose_faces_have_materials_is_drawn_by_them(tmp_path):
    m = _Material(tmp_path)
    quad = UsdGeom.Mesh(m.st.GetPrimAtPath("/a/quad"))
    quad.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([(0.5, 0.5, 0.5)])
    UsdShade.MaterialBindingAPI(quad.GetPrim()).UnbindAllBindings()
    subset = UsdShade.MaterialBindingAPI(quad.GetPrim()).CreateMaterialBindSubset("all", [0])
    UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(m.mat)
    m.surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((1.0, 0.0, 0.0))
    asset = ingest.load(m.save(), ReadOptions())
    assert asset.meshes[0].colors is None and asset.meshes[0].display_colors is not None


def test_a_primvar_reader_colour_with_an_opacity_map_keeps_a_white_factor(tmp_path):
    m = _Material(tmp_path)
    rd = UsdShade.Shader.Define(m.st, "/a/mat/colour")
    rd.CreateIdAttr("UsdPrimvarReader_float3")
    rd.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
    m.surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        rd.ConnectableAPI(), "result"
    )
    m.connect("opacity", _png(tmp_path / "o.png", np.full((4, 4), 128, np.uint8)), "r")
    mat = ingest.load(m.save(), ReadOptions()).materials[0]
    assert mat.base_color_factor == (1.0, 1.0, 1.0, 1.0)


def test_mono_modes_combine_decoded_channels_and_a_missing_mono_map_is_a_warning(tmp_path):
    from suture.pipeline.core.channels import AVERAGE, LUMINANCE, Channel, packed_pixels
    from suture.pipeline.core.model import Texture

    red = np.zeros((2, 2, 3), np.uint8)
    red[..., 0] = 255
    tex = Texture(tmp_path / _png(tmp_path / "red.png", red), "red.png")
    px = packed_pixels((Channel(tex, AVERAGE, srgb=True), Channel(tex, LUMINANCE, srgb=True), 1, 1))
    assert px[0, 0, 0] == 85 and px[0, 0, 1] == 54  # (1 + 0 + 0) / 3, 0.2126 of linear red
    usd = _omnipbr(
        tmp_path,
        """
                asset inputs:reflectionroughness_texture = @gone.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_texture_influence = 1""",
    )
    asset = ingest.load(usd, ReadOptions(allow_missing=True))  # it raised IndexError (exit 3)
    assert any("takes 0 where a missing texture's channel would be" in w for w in asset.warnings)


def test_a_materialx_image_without_a_colour_space_is_data(tmp_path):
    rgba = np.full((4, 4, 3), 163, np.uint8)
    _png(tmp_path / "rough.png", rgba)
    inputs = """                float inputs:specular_roughness.connect = </World/Looks/M/rough.outputs:out>"""
    nodes = IMAGE.format(name="rough", kind="float", out="float", file="rough.png", space="") + UV
    usd = _materialx(tmp_path, "ND_standard_surface_surfaceshader", inputs, nodes)
    mat, pixels, _ = _glb_material(usd, tmp_path)
    _, rough = _metal_rough(mat, pixels)
    np.testing.assert_allclose(rough, 163 / 255, atol=0.5 / 255)


def test_a_corrupt_packing_source_is_one_line_on_stderr(tmp_path, run_process):
    (tmp_path / "r.png").write_bytes(b"\x89PNG\r\n\x1a\nnot a png at all")
    obj = _obj(tmp_path, "map_Pr r.png\n")
    r = run_process("export", obj, "-o", tmp_path / "a.glb")
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1, r.err
    assert "r.png" in r.err and not (tmp_path / "a.glb").exists()


def test_mtl_maps_replaced_by_a_packed_texture_leave_no_texture_behind(tmp_path):
    _png(tmp_path / "kd.png", np.full((4, 4, 3), 90, np.uint8))
    _png(tmp_path / "d.png", np.full((4, 4), 255, np.uint8))
    asset = ingest.load(_obj(tmp_path, "map_Kd kd.png\nmap_d d.png\n"), ReadOptions())
    assert [t.name for t in asset.textures] == ["m_baseColor.png"]


def test_obj_export_of_a_missing_metal_rough_texture_keeps_its_factors(tmp_path, run):
    from suture.pipeline.core.model import Asset, Material, Mesh, Texture, TextureRef

    tri = np.array([[0, 1, 2]], np.int32)
    mesh = Mesh(name="t", points=np.eye(3), triangles=tri, material=0)
    mat = Material(name="m", roughness_factor=0.25, metallic_factor=0.5,
                   metallic_roughness=TextureRef(0))  # fmt: skip
    asset = Asset(name="a", meshes=[mesh], materials=[mat],
                  textures=[Texture(Path("gone.png"), "gone.png", missing=True)])  # fmt: skip
    from suture.pipeline.export.obj import write_obj

    write_obj(asset, tmp_path / "a.obj")
    mtl = (tmp_path / "a.mtl").read_text()
    assert "Pr 0.25\nPm 0.5\n" in mtl and "map_Pr" not in mtl


def test_a_float_input_from_rgb_keeps_its_scale_and_a_shared_missing_map_one_warning(tmp_path):
    m = _Material(tmp_path)
    _png(tmp_path / "ao.png", np.full((4, 4, 3), 200, np.uint8))
    m.connect("occlusion", "ao.png", "rgb", scale=(0.5, 0.5, 0.5, 1.0))
    mat, pixels, _ = _glb_material(m.save(), tmp_path)
    assert np.all(pixels["occlusion"][..., 0] == 100)
    (tmp_path / "two").mkdir()
    m = _Material(tmp_path / "two")
    _png(tmp_path / "two" / "r.png", np.full((4, 4), 204, np.uint8))
    m.connect("roughness", "r.png", "r")
    m.connect("metallic", "gone.png", "r")
    m.connect("occlusion", "gone.png", "g")  # another UsdUVTexture naming the same file
    m.textures.pop("gone.png")
    m.connect("occlusion", "gone.png", "g")
    asset = ingest.load(m.save(), ReadOptions(allow_missing=True))
    assert sum("missing texture file 'gone.png'" in w for w in asset.warnings) == 1


def test_omnipbr_orm_at_half_influence_of_a_zero_constant_keeps_the_half(tmp_path):
    """The ORM texture, in glTF's layout, was used as it is with factor 1: roughness 0 + 0.5 *
    (map - 0) read as the map."""
    orm = np.zeros((4, 4, 3), np.uint8)
    orm[..., 1], orm[..., 2] = 200, 255
    _png(tmp_path / "orm.png", orm)
    usd = _omnipbr(
        tmp_path,
        """
                bool inputs:enable_ORM_texture = 1
                asset inputs:ORM_texture = @orm.png@ (colorSpace = "raw")
                float inputs:reflection_roughness_constant = 0
                float inputs:reflection_roughness_texture_influence = 0.5
                float inputs:metallic_texture_influence = 1""",
    )
    mat = ingest.load(usd, ReadOptions()).materials[0]
    assert (mat.roughness_factor, mat.metallic_factor) == (0.5, 1.0)
