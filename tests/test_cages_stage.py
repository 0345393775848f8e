"""The cage commands: bind into cage.usdc, deform into deform.usdc, influence colours."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import trimesh
from pxr import Usd, UsdGeom, Vt
from suture.pipeline import export
from suture.pipeline.cages.stage import BindOptions
from suture.pipeline.core.errors import OptionError
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.model import Asset, Mesh

from tests.test_cages_rig import hexa


def setup(tmp_path):
    bar = trimesh.creation.box(extents=(1.8, 0.8, 0.8)).subdivide()
    bar.apply_translation([1.0, 0.5, 0.5])
    a = tmp_path / "asset"
    write_asset_dir(
        Asset(
            name="bar",
            meshes=[Mesh("bar", np.asarray(bar.vertices, float), np.asarray(bar.faces, np.int32))],
        ),
        a,
        "0.1.0",
    )
    va, fa = hexa((0, 0, 0), (1, 1, 1))
    vb, fb = hexa((1, 0, 0), (2, 1, 1))
    export.save(
        Asset(
            name="rig",
            meshes=[Mesh("A", va, fa.astype(np.int32)), Mesh("B", vb, fb.astype(np.int32))],
        ),
        tmp_path / "rig.usda",
    )
    return a, bar, (va, fa), (vb, fb)


def test_bind_deform_influence(tmp_path, run):
    a, bar, _, (vb, fb) = setup(tmp_path)
    desc = tmp_path / "cages.json"
    desc.write_text(json.dumps({"cages": {"B": {"coords": "gc", "h": 0.4, "borders": {"A": 0.3}}}}))
    r = run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "--per-cage", desc, "--json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert [(c["name"], c["coords"], c["h"]) for c in rep["cages"]] == [
        ("A", "mvc", 0.6),
        ("B", "gc", 0.4),
    ]
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    mesh = stage.GetPrimAtPath("/bar/Geom/bar")
    assert "SutureCageBindingAPI" in mesh.GetAppliedSchemas()
    assert len(mesh.GetAttribute("suture:cage:vertexWeights:indptr").Get()) == len(bar.vertices) + 1
    cage_b = stage.GetPrimAtPath("/bar/Rig/B")
    assert (
        "SutureCageAPI" in cage_b.GetAppliedSchemas()
        and cage_b.GetAttribute("suture:cage:coords").Get() == "gc"
    )
    assert list(cage_b.GetAttribute("suture:cage:borderCages").Get()) == ["A"]
    assert list(cage_b.GetAttribute("suture:cage:borderH").Get()) == [pytest.approx(0.3)]
    # A time-sampled pose: frame 1 at rest, frame 10 translated (GC and MVC both reproduce translations).
    pose = Usd.Stage.CreateNew(str(tmp_path / "pose.usda"))
    m = UsdGeom.Mesh.Define(pose, "/B")
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(vb.astype(np.float32)), 1.0)
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy((vb + [0.0, 0.0, 0.0]).astype(np.float32)), 10.0)
    ma = UsdGeom.Mesh.Define(pose, "/A")
    va = hexa((0, 0, 0), (1, 1, 1))[0]
    ma.GetPointsAttr().Set(
        Vt.Vec3fArray.FromNumpy((va + [0.5, 0.25, 0.0]).astype(np.float32)), 10.0
    )
    ma.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(va.astype(np.float32)), 1.0)
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy((vb + [0.5, 0.25, 0.0]).astype(np.float32)), 10.0)
    pose.GetRootLayer().Save()
    r = run("cage", "deform", a, "--pose", tmp_path / "pose.usda", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["time_samples"] == [1.0, 10.0]
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    pts = UsdGeom.Mesh(stage.GetPrimAtPath("/bar/Geom/bar")).GetPointsAttr()
    np.testing.assert_allclose(
        np.asarray(pts.Get(1.0)), bar.vertices, atol=1e-5
    )  # rest pose reproduces the mesh
    np.testing.assert_allclose(
        np.asarray(pts.Get(10.0)), bar.vertices + [0.5, 0.25, 0.0], atol=1e-5
    )
    assert run("cage", "influence", a).code == 0
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    color = np.asarray(
        UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/bar/Geom/bar")).GetPrimvar("displayColor").Get()
    )
    assert (
        color.shape == (len(bar.vertices), 3)
        and color[:, 0].min() < 0.1
        and color[:, 0].max() > 0.9
    )
    # the map is drawn over a material too: marked as vertex colours (a displayColor beside a
    # material is otherwise a viewport colour, neither rendered nor exported)
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/bar/Geom/bar")).GetPrimvar("displayColor")
    assert pv.GetAttr().GetCustomDataByKey("suture:vertexColors") is True
    assert run("validate", a).code == 0
    # A static pose moving the whole rig away, then a rebind: it must bind the rest pose, not the
    # deformed points (which now lie outside the rig).
    va = hexa((0, 0, 0), (1, 1, 1))[0]
    export.save(
        Asset(
            name="away",
            meshes=[
                Mesh("A", va + [5.0, 0, 0], hexa((0, 0, 0), (1, 1, 1))[1]),
                Mesh("B", vb + [5.0, 0, 0], fb.astype(np.int32)),
            ],
        ),
        tmp_path / "away.usda",
    )
    assert run("cage", "deform", a, "--pose", tmp_path / "away.usda", "--force").code == 0
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    assert (
        np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/bar/Geom/bar")).GetPointsAttr().Get())[
            :, 0
        ].min()
        > 4.0
    )
    r = run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "--force")
    assert r.code == 0, r.err


def test_cage_errors(tmp_path, run):
    a, bar, (va, fa), _ = setup(tmp_path)
    export.save(
        Asset(name="small", meshes=[Mesh("A", va, fa.astype(np.int32))]), tmp_path / "small.usda"
    )
    r = run("cage", "bind", a, "--cages", tmp_path / "small.usda")
    assert r.code == 3 and "points lie outside every cage" in r.err and "/bar/Geom/bar" in r.err
    r = run("cage", "deform", a, "--pose", tmp_path / "rig.usda")
    assert r.code == 2 and "no cage binding (run suture cage bind first)" in r.err
    bad = tmp_path / "bad.json"
    bad.write_text('{"cages": {"A": {"coords": "xyz"}}}')
    r = run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "--per-cage", bad)
    assert r.code == 3 and "unknown coords 'xyz'" in r.err
    bad.write_text('{"cages": {"Z": {"h": 0.5}}}')
    r = run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "--per-cage", bad)
    assert (
        r.code == 3 and r.err == f"suture: error: {bad}: per-cage settings name unknown cages: Z\n"
    )


@pytest.mark.parametrize(
    "settings, problem",
    [
        ({"h": "x"}, 'h must be a number in (0, 1], not "x"'),
        ({"h": [1]}, "h must be a number in (0, 1], not [1]"),
        ({"h": -1}, "h must be a number in (0, 1], not -1"),
        ({"h": 2}, "h must be a number in (0, 1], not 2"),
        ({"parent": 5}, "parent must be a cage's name, not 5"),
        ({"borders": {"A": 0}}, "borders maps adjacent cage names to h values in (0, 1]"),
        ({"borders": {"A": "x"}}, "borders maps adjacent cage names to h values in (0, 1]"),
    ],
)
def test_per_cage_values_of_the_wrong_type_are_the_files_error(tmp_path, run, settings, problem):
    """A per-cage h of text or a list ended in an internal error (float() of it) once binding ran;
    the file's values are checked as it is read, and a mapping given to BindOptions the same."""
    a, *_ = setup(tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"cages": {"B": settings}}))
    r = run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "--per-cage", bad)
    assert r.code == 3 and r.err == f"suture: error: {bad}: cage B: {problem}\n", r.err
    assert not (a / "cage.usdc").exists()
    with pytest.raises(
        OptionError, match=re.escape(f"BindOptions.per_cage is wrong: cage B: {problem}")
    ):
        BindOptions(per_cage={"B": settings})


def test_cage_file_errors_name_the_file(tmp_path, run):
    a, _, (va, fa), _ = setup(tmp_path)
    rig = tmp_path / "open.obj"
    export.save(Asset(name="open", meshes=[Mesh("A", va, fa[:-2].astype(np.int32))]), rig)
    r = run("cage", "bind", a, "--cages", rig)
    assert r.code == 3 and r.err == f"suture: error: {rig}: cage A is open or non-manifold\n"
    inward = tmp_path / "inward.usda"
    export.save(Asset(name="in", meshes=[Mesh("A", va, fa[:, ::-1].astype(np.int32))]), inward)
    r = run("cage", "bind", a, "--cages", inward)
    assert r.code == 3 and r.err.startswith(f"suture: error: {inward}: cage A has inward faces")


def test_multi_level_rig_through_the_commands(tmp_path, run):
    a, bar, (va, fa), (vb, fb) = setup(tmp_path)
    vp, fp = hexa((-0.5, -0.5, -0.5), (2.5, 1.5, 1.5))
    rig = Asset(
        name="rig",
        meshes=[
            Mesh("A", va, fa.astype(np.int32)),
            Mesh("B", vb, fb.astype(np.int32)),
            Mesh("P", vp, fp.astype(np.int32)),
        ],
    )
    export.save(rig, tmp_path / "rig2.usda")
    desc = tmp_path / "levels.json"
    desc.write_text(json.dumps({"cages": {"A": {"parent": "P"}, "B": {"parent": "P"}}}))
    assert run("cage", "bind", a, "--cages", tmp_path / "rig2.usda", "--per-cage", desc).code == 0
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    cage_a = stage.GetPrimAtPath("/bar/Rig/A")
    assert [str(t) for t in cage_a.GetRelationship("suture:cage:parent").GetTargets()] == [
        "/bar/Rig/P"
    ]
    assert stage.GetPrimAtPath("/bar/Rig/P").GetAttribute("suture:cage:level").Get() == 1
    export.save(
        Asset(name="pose", meshes=[Mesh("P", vp + [0.0, 0.4, 0.0], fp.astype(np.int32))]),
        tmp_path / "pose2.usda",
    )
    r = run("cage", "deform", a, "--pose", tmp_path / "pose2.usda", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["cages_posed"] == ["P"]
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    pts = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/bar/Geom/bar")).GetPointsAttr().Get())
    np.testing.assert_allclose(
        pts, bar.vertices + [0.0, 0.4, 0.0], atol=1e-5
    )  # the parent carries both leaves


def _rig_file(tmp_path, name: str, va, vb, shift=(0.0, 0.0, 0.0), names=("A", "B")) -> None:
    fa = hexa((0, 0, 0), (1, 1, 1))[1].astype(np.int32)
    meshes = [Mesh(names[0], va + shift, fa), Mesh(names[1], vb + shift, fa)]
    export.save(Asset(name="rig", meshes=meshes), tmp_path / name)


@pytest.mark.parametrize("fmt", [".obj", ".glb"])
def test_cages_and_pose_in_any_mesh_format(tmp_path, run, fmt):
    """cage bind --cages and cage deform --pose take the same formats (OBJ was refused as a pose)."""
    a, bar, (va, _), (vb, _) = setup(tmp_path)
    _rig_file(tmp_path, f"rig{fmt}", va, vb)
    assert run("cage", "bind", a, "--cages", tmp_path / f"rig{fmt}").code == 0
    _rig_file(tmp_path, f"posed{fmt}", va, vb, shift=(0.5, 0.0, 0.0))
    r = run("cage", "deform", a, "--pose", tmp_path / f"posed{fmt}", "--json")
    assert r.code == 0, r.err
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    pts = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/bar/Geom/bar")).GetPointsAttr().Get())
    np.testing.assert_allclose(pts, np.asarray(bar.vertices) + [0.5, 0, 0], atol=1e-4)


def test_pose_with_nan_or_other_cages_is_named(tmp_path, run):
    a, _, (va, _), (vb, _) = setup(tmp_path)
    assert run("cage", "bind", a, "--cages", tmp_path / "rig.usda").code == 0
    bad = vb.copy()
    bad[3, 1] = np.nan
    _rig_file(tmp_path, "nan.usda", va, bad)
    r = run("cage", "deform", a, "--pose", tmp_path / "nan.usda")
    assert (
        r.code == 3
        and r.err == f"suture: error: {tmp_path / 'nan.usda'}: cage B: NaN/Inf posed points\n"
    )
    assert not (a / "deform.usdc").exists()
    _rig_file(tmp_path, "other.usda", va, vb, names=("A", "Z"))
    r = run("cage", "deform", a, "--pose", tmp_path / "other.usda")
    assert r.code == 0, r.err
    pose = tmp_path / "other.usda"
    assert f"suture: warning: {pose}: meshes that name no cage, ignored: Z\n" in r.err
    assert f"suture: warning: {pose}: no mesh for cages B; they keep their rest shape\n" in r.err
