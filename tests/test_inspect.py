"""The inspect stage: the figures of an asset, as text and as JSON."""

from __future__ import annotations

import json


def test_inspect_json(fixtures, run):
    r = run("inspect", fixtures / "two_meshes.gltf", "--json")
    assert r.code == 0
    rep = json.loads(r.out)
    assert rep["triangles"] == 12 + 320 and rep["vertices"] == 8 + 162
    assert rep["seam_edges"] == 0 and rep["uv_sets"] == []
    assert [m["name"] for m in rep["meshes"]] == ["body", "hand"]
    assert rep["meshes"][1]["triangles"] == 320 and rep["meshes"][1]["material"] == "steel"
    assert rep["materials"] == ["red", "steel"]
    r = run("inspect", fixtures / "torus.glb", "--json")
    rep = json.loads(r.out)
    assert rep["textures"] == [{"name": "torus_field.png", "width": 256, "height": 256}]
    assert rep["uv_charts"] > 5 and rep["seam_edges"] > 0
    assert (
        rep["degenerate_triangles"] == 0
        and rep["nonmanifold_edges"] == 0
        and rep["boundary_edges"] == 0
    )


def test_inspect_counts_defects(corpus, run):
    rep = json.loads(run("inspect", corpus / "draco/testdata/deg_faces.obj", "--json").out)
    assert rep["nonmanifold_edges"] == 1 and rep["boundary_edges"] == 4
    assert rep["degenerate_triangles"] >= 1


def test_inspect_asset_lists_layers(fixtures, tmp_path, run):
    assert run("ingest", fixtures / "no_uv.obj", "-o", tmp_path / "a").code == 0
    assert run("unwrap", tmp_path / "a", "--resolution", "256").code == 0
    rep = json.loads(run("inspect", tmp_path / "a", "--json").out)
    assert rep["layers"] == [
        {"layer": "./uv.usdc", "exists": True},
        {"layer": "./geom.usdc", "exists": True},
    ]
    assert rep["uv_charts"] > 1 and rep["uv_sets"] == ["st"]


def test_inspect_from_python_equals_the_json_report(fixtures, run):
    from suture.pipeline.inspect import InspectResult, inspect_file

    r = inspect_file(fixtures / "torus.glb")
    assert isinstance(r, InspectResult)
    assert r.meshes[0].uv_charts == r.uv_charts > 5
    assert r.textures[0].name == "torus_field.png" and (
        r.textures[0].width,
        r.textures[0].height,
    ) == (256, 256)
    assert r.report() == json.loads(run("inspect", fixtures / "torus.glb", "--json").out)
