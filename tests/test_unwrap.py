"""The unwrap stage: xatlas atlases, the baked field, uv.usdc."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom
from suture.pipeline.validate.stage import validate_asset


def test_unwrap_skips_meshes_with_uvs_unless_all(fixtures, tmp_path, run):
    """A second run unwraps the meshes the first did (their UVs are its own): without --force it
    refuses to replace uv.usdc, with it it replaces it; the torus, whose texture reads the UVs it
    came with, is re-atlased only with --all."""
    a = tmp_path / "a"
    assert run("ingest", fixtures / "demo" / "scene.glb", "-o", a).code == 0
    r = run("unwrap", a, "--json", "--resolution", "256")
    rep = json.loads(r.out)
    assert [m["mesh"] for m in rep["meshes"]] == ["/scene/Geom/capsule/capsule"]
    assert rep["skipped"] == ["/scene/Geom/torus/torus"]
    assert rep["meshes"][0]["charts"] > 1 and 1.0 <= rep["meshes"][0]["l2_stretch"] < 1.5
    first = (a / "uv.usdc").read_bytes()
    r = run("unwrap", a, "--resolution", "256")
    assert r.code == 2 and "uv.usdc" in r.err
    rep = json.loads(run("unwrap", a, "--force", "--json", "--resolution", "256").out)
    assert [m["mesh"] for m in rep["meshes"]] == ["/scene/Geom/capsule/capsule"]
    assert (a / "uv.usdc").read_bytes() == first  # the same atlas again
    rep = json.loads(run("unwrap", a, "--all", "--force", "--json", "--resolution", "256").out)
    assert len(rep["meshes"]) == 2 and rep["skipped"] == []


def test_unwrap_bake_field_paints_the_surface(fixtures, tmp_path, run):
    from suture.pipeline import ingest
    from suture.pipeline.core.images import read_image
    from suture.pipeline.unwrap import field_colors

    a = tmp_path / "a"
    assert run("ingest", fixtures / "no_uv.obj", "-o", a).code == 0
    assert run("unwrap", a, "--bake-field", "--resolution", "256").code == 0
    asset = ingest.load(a)
    m = asset.meshes[0]
    img = read_image(a / "textures" / "no_uv_field.png")
    # At each triangle's centroid in UV, the texture holds the field at the 3D centroid.
    st = m.uv_sets["st"].corners().reshape(-1, 3, 2).mean(1)
    i = np.clip((st[:, 0] * 256).astype(int), 0, 255)
    j = np.clip(((1 - st[:, 1]) * 256).astype(int), 0, 255)
    want = field_colors(m.points[m.triangles].mean(1), m.points.min(0), m.points.max(0))
    got = img[j, i, :3]
    close = np.abs(got - want).max(1) < 0.06
    assert close.mean() > 0.9


def test_unwrap_layer_composes_over_geom(fixtures, tmp_path, run):
    out = tmp_path / "a"
    assert run("ingest", fixtures / "no_uv.obj", "-o", out).code == 0
    r = run("unwrap", out, "--resolution", "256", "--bake-field", "--json")
    assert r.code == 0, r.err
    root = Sdf.Layer.FindOrOpen(str(out / "asset.usda"))
    assert list(root.subLayerPaths) == ["./uv.usdc", "./geom.usdc"]
    geom = Sdf.Layer.FindOrOpen(str(out / "geom.usdc"))
    mesh_path = "/no_uv/Geom/no_uv"
    assert (
        geom.GetPrimAtPath(mesh_path).properties.get("primvars:st") is None
    )  # ingest layer untouched
    stage = Usd.Stage.Open(str(out / "asset.usda"))
    st = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(mesh_path)).GetPrimvar("st")
    assert len(st.GetIndices()) == 3 * 320
    assert np.asarray(st.Get()).min() >= 0 and np.asarray(st.Get()).max() <= 1
    assert validate_asset(out).ok


def test_unwrap_from_python_with_its_options(fixtures, tmp_path):
    from suture.pipeline.core.errors import OptionError
    from suture.pipeline.ingest.stage import ingest_file
    from suture.pipeline.unwrap.stage import UnwrapOptions, UnwrapResult, unwrap_asset

    a = tmp_path / "a"
    ingest_file(fixtures / "demo" / "scene.glb", a)
    r = unwrap_asset(a, UnwrapOptions(resolution=128, bake_field=True))
    assert isinstance(r, UnwrapResult) and r.layer == a / "uv.usdc"
    assert [m.mesh for m in r.meshes] == ["/scene/Geom/capsule/capsule"]
    assert r.meshes[0].texture == "textures/capsule_field.png" and r.meshes[0].charts > 1
    assert r.report()["skipped"] == ["/scene/Geom/torus/torus"]
    with pytest.raises(OptionError, match=r"^UnwrapOptions.resolution must be 16..16384, not 3$"):
        UnwrapOptions(resolution=3)


def test_unwrap_rerun_keeps_names_apart_and_honours_the_limits(tmp_path, run, fixtures):
    """Meshes "a.b" and "a b" are prims a_b and a_b_1: one field texture each. A second run reads
    the asset without its uv.usdc and still under --max-triangles."""
    src = tmp_path / "two.obj"
    src.write_text(
        "o a.b\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no a b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n"
    )
    a = tmp_path / "a"
    assert run("ingest", src, "-o", a).code == 0
    assert run("unwrap", a, "--bake-field", "--resolution", "64").code == 0
    assert sorted(p.name for p in (a / "textures").iterdir()) == [
        "a_b_1_field.png",
        "a_b_field.png",
    ]
    r = run("unwrap", a, "--force", "--bake-field", "--resolution", "64", "--max-triangles", "1")
    assert r.code == 3 and "over the max_triangles limit of 1" in r.err
