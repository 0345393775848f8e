"""UsdPreviewSurface inputs are read through their connections as DCCs author them: a value on the
material's interface input (Houdini, Maya), a texture inside a NodeGraph, a primvar reader whose
varname is connected to the material's ``frame:stPrimvarName`` (Blender). Each was read as
nothing: the default grey, no texture, the ``st`` UV set whatever the mesh's was named."""

from __future__ import annotations

import shutil
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from suture.pipeline import ingest

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


def _stage(path: Path) -> Usd.Stage:
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/a").GetPrim())
    return st


def _quad(st: Usd.Stage, path: str, material: UsdShade.Material, uv: str = "st") -> None:
    m = UsdGeom.Mesh.Define(st, path)
    m.CreateSubdivisionSchemeAttr("none")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([4])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar(
        uv, Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    pv.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(material)


def _surface(st: Usd.Stage, path: str) -> tuple[UsdShade.Material, UsdShade.Shader]:
    mat = UsdShade.Material.Define(st, path)
    surf = UsdShade.Shader.Define(st, f"{path}/pbr")
    surf.CreateIdAttr("UsdPreviewSurface")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    return mat, surf


def _texture(st: Usd.Stage, parent: str, reader_input=None) -> UsdShade.Shader:
    tex = UsdShade.Shader.Define(st, f"{parent}/tex")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("tex.png")
    rd = UsdShade.Shader.Define(st, f"{parent}/uv")
    rd.CreateIdAttr("UsdPrimvarReader_float2")
    vn = rd.CreateInput("varname", Sdf.ValueTypeNames.Token)
    if reader_input is None:
        vn.Set("st")
    else:
        vn.ConnectToSource(reader_input)
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(rd.ConnectableAPI(), "result")
    return tex


def _folder(tmp_path: Path) -> Path:
    shutil.copy(FIXTURES / "capsule" / "capsule_field.png", tmp_path / "tex.png")
    return tmp_path / "a.usda"


_XF_TYPES = {
    "scale": Sdf.ValueTypeNames.Float2,
    "rotation": Sdf.ValueTypeNames.Float,
    "translation": Sdf.ValueTypeNames.Float2,
}


def _textured_quad(st: Usd.Stage, **transform) -> UsdShade.Shader:
    """The quad /a/q whose material M's base colour is tex.png (through a UsdTransform2d of the
    ``transform`` inputs: scale, rotation, translation, when given); returns the texture shader."""
    mat, surf = _surface(st, "/a/mtl/M")
    tex = _texture(st, "/a/mtl/M")
    if transform:
        xf = UsdShade.Shader.Define(st, "/a/mtl/M/xf")
        xf.CreateIdAttr("UsdTransform2d")
        for name, value in transform.items():
            kind = _XF_TYPES[name]
            xf.CreateInput(name, kind).Set(
                Gf.Vec2f(*value) if kind == _XF_TYPES["scale"] else value
            )
        xf.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(
            UsdShade.Shader(st.GetPrimAtPath("/a/mtl/M/uv")).ConnectableAPI(), "result"
        )
        tex.GetInput("st").ConnectToSource(xf.ConnectableAPI(), "result")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.ConnectableAPI(), "rgb"
    )
    _quad(st, "/a/q", mat)
    return tex


def test_a_value_on_the_material_interface(tmp_path):
    st = _stage(_folder(tmp_path))
    mat, surf = _surface(st, "/a/mtl/M")
    mat.CreateInput("color", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 0, 0))
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        mat.GetInput("color")
    )
    mat.CreateInput("rough", Sdf.ValueTypeNames.Float).Set(0.25)
    surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).ConnectToSource(mat.GetInput("rough"))
    _quad(st, "/a/q", mat)
    st.Save()
    (m,) = ingest.load(tmp_path / "a.usda").materials
    assert m.base_color_factor == (1.0, 0.0, 0.0, 1.0) and m.roughness_factor == 0.25


def test_a_texture_inside_a_node_graph(tmp_path):
    st = _stage(_folder(tmp_path))
    mat, surf = _surface(st, "/a/mtl/M")
    ng = UsdShade.NodeGraph.Define(st, "/a/mtl/M/ng")
    tex = _texture(st, "/a/mtl/M/ng")
    out = ng.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    out.ConnectToSource(tex.ConnectableAPI(), "rgb")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(out)
    _quad(st, "/a/q", mat)
    st.Save()
    a = ingest.load(tmp_path / "a.usda")
    ref = a.materials[0].base_color
    assert ref is not None and a.textures[ref.texture].name == "tex.png" and ref.uv_set == "st"


def test_blender_style_uv_set_name_through_the_interface(tmp_path, run):
    st = _stage(_folder(tmp_path))
    mat, surf = _surface(st, "/a/mtl/M")
    name = mat.CreateInput("frame:stPrimvarName", Sdf.ValueTypeNames.Token)
    name.Set("UVMap")
    tex = _texture(st, "/a/mtl/M", name)
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.ConnectableAPI(), "rgb"
    )
    _quad(st, "/a/q", mat, uv="UVMap")
    st.Save()
    a = ingest.load(tmp_path / "a.usda")
    assert a.materials[0].base_color.uv_set == "UVMap"
    assert a.warnings == []  # the material's UV set is the mesh's: exported as TEXCOORD_0
    assert run("export", tmp_path / "a.usda", "-o", tmp_path / "a.glb").code == 0
    back = ingest.load(tmp_path / "a.glb")
    assert back.materials[0].base_color is not None and list(back.meshes[0].uv_sets) == ["st"]


def test_a_texture_transform_reads_a_transformed_uv_set(tmp_path, run):
    """UsdTransform2d (scale, then rotate counter-clockwise in degrees, then translate) gives the
    texture a UV set of its own, exported as the material's TEXCOORD (it was read untransformed)."""
    import numpy as np

    st = _stage(_folder(tmp_path))
    _textured_quad(st, scale=(2, 3), rotation=90.0, translation=(0.5, 0.25))
    st.Save()
    a = ingest.load(tmp_path / "a.usda")
    assert a.materials[0].base_color.uv_set == "st_transform0" and a.warnings == []
    mesh = a.meshes[0]
    uv, moved = mesh.uv_sets["st"].corners(), mesh.uv_sets["st_transform0"].corners()
    # (u, v) -> scale (2u, 3v) -> rotate 90 degrees (-3v, 2u) -> translate
    np.testing.assert_allclose(moved, np.c_[-3 * uv[:, 1] + 0.5, 2 * uv[:, 0] + 0.25], atol=1e-6)
    assert run("export", tmp_path / "a.usda", "-o", tmp_path / "a.glb").code == 0
    back = ingest.load(tmp_path / "a.glb")
    ref = back.materials[0].base_color
    got = back.meshes[0].uv_sets[ref.uv_set].corners()
    np.testing.assert_allclose(np.sort(got, axis=0), np.sort(moved, axis=0), atol=1e-6)


def test_a_udim_tile_set_is_named_as_such(tmp_path, run):
    st = _stage(_folder(tmp_path))
    _textured_quad(st).GetInput("file").Set("maps/tex.<UDIM>.png")
    st.Save()
    (tmp_path / "maps").mkdir()
    for tile in ("1001", "1002"):
        shutil.copy(tmp_path / "tex.png", tmp_path / "maps" / f"tex.{tile}.png")
    r = run("inspect", tmp_path / "a.usda")
    assert r.code == 3
    assert r.err.strip() == (
        f"suture: error: {tmp_path / 'a.usda'}: texture 'maps/tex.<UDIM>.png' is a UDIM tile set (2 "
        "tiles beside it), which suture does not read: one texture per material slot (shader "
        "/a/mtl/M/tex) (use --allow-missing to go on without it, keeping its path)"
    )


def test_render_samples_the_texture_through_its_transform(tmp_path, run):
    """The renderer samples a base colour through the UV set it reads: the transformed quad renders
    as the same quad with those UVs authored (it sampled st, untransformed)."""
    import numpy as np
    from suture.pipeline.render.stage import RenderOptions
    from suture.pipeline.render.stage import run as render

    images = []
    for moved in (True, False):
        folder = tmp_path / ("moved" if moved else "plain")
        folder.mkdir()
        st = _stage(_folder(folder))
        _textured_quad(st, **({"scale": (0.5, 0.5), "translation": (0.25, 0.25)} if moved else {}))
        if not moved:  # the transformed UVs, authored
            pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/a/q")).GetPrimvar("st")
            pv.Set([(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)])
        st.Save()
        assert run("ingest", folder / "a.usda", "-o", folder / "asset").code == 0
        opts = RenderOptions(width=48, height=48, view="front", shadow_samples=0, ao_samples=0)
        images.append(render(folder / "asset", opts).image)
    assert np.abs(images[0] - images[1]).max() < 1e-5
    assert images[0][..., :3].std() > 0.01  # the texture shows


def test_a_transformed_set_does_not_take_a_meshs_own_primvar_name(tmp_path):
    st = _stage(_folder(tmp_path))
    _textured_quad(st, scale=(2, 2))
    own = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/a/q")).CreatePrimvar(
        "st_transform0", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    own.Set([(0.1, 0.1)] * 4)
    st.Save()
    a = ingest.load(tmp_path / "a.usda")
    assert a.materials[0].base_color.uv_set == "st_transform1"
    sets = a.meshes[0].uv_sets
    assert sets["st_transform0"].corners().tolist() == [[0.1, 0.1]] * 4 or (
        abs(sets["st_transform0"].corners() - 0.1).max() < 1e-6
    )
    assert abs(sets["st_transform1"].corners() - 2 * sets["st"].corners()).max() < 1e-6


def test_seams_build_on_st_skips_a_texture_read_through_another_set(tmp_path, run):
    """A base colour read through a transformed set is sewn on that set, which --uv-set names (a
    map built on st was of another texture space)."""
    st = _stage(_folder(tmp_path))
    _textured_quad(st, rotation=90.0)
    st.Save()
    assert run("ingest", tmp_path / "a.usda", "-o", tmp_path / "asset").code == 0
    r = run("seams", "build", tmp_path / "asset")
    assert r.code == 3 and "no mesh with a base-colour texture on UV set 'st'" in r.err, r.err
    assert run("seams", "build", tmp_path / "asset", "--uv-set", "st_transform0").code == 0
