"""The command line as scripts use it: outputs, exit codes, one-line errors, --force, --json."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest
from suture.cli.app import cli

COMMANDS = [
    "ingest",
    "export",
    "convert",
    "unwrap",
    "inspect",
    "validate",
    "demo",
    "cluster",
    "render",
    "cage",
    "seams",
]
SUBCOMMANDS = ["cage bind", "cage deform", "cage influence", "seams measure", "seams bake"]
MALFORMED = {
    "malformed_json.gltf": "malformed JSON",
    "missing_buffer.gltf": "missing buffer 0 file 'does_not_exist.bin'",
    "missing_texture.gltf": "missing texture file 'missing_texture.png'",
    "uri_escape.gltf": "escapes the input's folder",
    "absolute_uri.gltf": "is absolute",
    "data_uri_mismatch.gltf": "data URI holds 44 bytes but byteLength is 108",
    "accessor_out_of_range.gltf": "accessor 0: data reads 3600 bytes but its bufferView holds 36",
    "view_out_of_range.gltf": "bufferView 0 (offset 0, length 4000) exceeds buffer 0",
    "missing_accessor.gltf": "indices refers to a missing object",
    "index_out_of_range.gltf": "index 9 out of range (3 vertices)",
    "nan_positions.gltf": "NaN/Inf",
    "empty_mesh.gltf": "no triangle meshes",
    "points_only.gltf": "no triangle meshes",
    "draco.gltf": "KHR_draco_mesh_compression is not supported",
    "meshopt.gltf": "EXT_meshopt_compression is not supported",
    "not_an_object.gltf": "not a JSON object",
    "truncated.glb": "GLB length mismatch",
    "bad_magic.glb": "bad magic",
    "length_mismatch.glb": "GLB length mismatch",
    "empty.glb": "file is empty",
    "unsupported.fbx": "unsupported format '.fbx'",
}


def digest(folder):
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("command", COMMANDS + SUBCOMMANDS)
def test_help_has_an_example(run, command):
    r = run(*command.split(), "--help")
    assert r.code == 0
    assert "Example: suture " + command in r.out
    if command not in ("cage", "seams"):  # groups only list their commands
        assert "--quiet" in r.out and "--debug" in r.out


@pytest.mark.parametrize("name, message", sorted(MALFORMED.items()))
def test_bad_input_is_one_line_and_exit_3(fixtures, tmp_path, run, name, message):
    src = fixtures / "malformed" / name
    r = run("ingest", src, "-o", tmp_path / "out")
    assert r.code == 3
    assert r.out == ""
    assert r.err.count("\n") == 1 and "Traceback" not in r.err
    assert r.err.startswith(f"suture: error: {src}: ")
    assert message in r.err
    assert not (tmp_path / "out").exists()
    assert list(tmp_path.iterdir()) == []  # nothing half-written, no staging leftovers


def test_errors_have_no_traceback_unless_debug(fixtures, tmp_path, run_process):
    r = run_process("inspect", fixtures / "malformed" / "truncated.glb")
    assert r.code == 3 and "Traceback" not in r.err and r.err.count("\n") == 1
    r = run_process("inspect", fixtures / "malformed" / "truncated.glb", "--debug")
    assert r.code == 3 and "Traceback" in r.err


def test_points_with_triangles_warns(fixtures, tmp_path, run):
    r = run("ingest", fixtures / "malformed" / "points_and_triangles.gltf", "-o", tmp_path / "a")
    assert r.code == 0
    assert "warning: " in r.err and "point/line primitive skipped" in r.err
    r = run(
        "ingest",
        fixtures / "malformed" / "points_and_triangles.gltf",
        "-o",
        tmp_path / "b",
        "--quiet",
    )
    assert r.code == 0 and r.out == "" and r.err == ""


def test_allow_external(fixtures, tmp_path, run):
    inner = tmp_path / "in"
    inner.mkdir()
    shutil.copy(fixtures / "malformed" / "uri_escape.gltf", inner / "x.gltf")
    shutil.copy(fixtures / "malformed" / "valid_triangle.glb", tmp_path / "outside.bin")
    doc = json.loads((inner / "x.gltf").read_text())
    valid = json.loads((fixtures / "malformed" / "valid_triangle.gltf").read_text())
    import base64

    (tmp_path / "outside.bin").write_bytes(
        base64.b64decode(valid["buffers"][0]["uri"].split(",", 1)[1])
    )
    doc["buffers"][0]["byteLength"] = valid["buffers"][0]["byteLength"]
    (inner / "x.gltf").write_text(json.dumps(doc))
    assert run("inspect", inner / "x.gltf").code == 3
    r = run("inspect", inner / "x.gltf", "--allow-external", "--json")
    assert r.code == 0 and json.loads(r.out)["triangles"] == 1


def test_existing_output_needs_force(fixtures, tmp_path, run):
    out = tmp_path / "a"
    assert run("ingest", fixtures / "torus.glb", "-o", out).code == 0
    before = digest(out)
    r = run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", out)
    assert r.code == 2 and "already exists (use --force to replace it)" in r.err
    assert digest(out) == before
    assert run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", out, "--force").code == 0
    assert "capsule_field.png" in {p.name for p in (out / "textures").iterdir()}
    glb = tmp_path / "x.glb"
    assert run("export", out, "-o", glb).code == 0
    assert run("export", out, "-o", glb).code == 2
    assert run("export", out, "-o", glb, "--force").code == 0


def test_inputs_are_never_modified(fixtures, tmp_path, run):
    src = tmp_path / "src"
    shutil.copytree(fixtures, src, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    before = digest(src)
    for name in ("torus.glb", "capsule/capsule.gltf", "two_meshes.gltf", "no_uv.obj", "strips.ply"):
        stem = name.replace("/", "_")
        assert run("inspect", src / name).code == 0
        assert run("convert", src / name, tmp_path / "o" / stem / "x.usdz").code == 0
        assert run("convert", src / name, tmp_path / "o" / stem / "x.gltf").code == 0
    assert digest(src) == before


def test_failed_write_leaves_nothing(fixtures, tmp_path, run, monkeypatch):
    from suture import _native

    def boom(*a, **k):
        raise _native.FormatError("disk full")

    monkeypatch.setattr(_native, "write_gltf", boom)
    r = run("convert", fixtures / "capsule" / "capsule.gltf", tmp_path / "x.gltf")
    assert r.code == 4 and "disk full" in r.err
    assert list(tmp_path.iterdir()) == []


def test_internal_error_exit_4(fixtures, tmp_path, run, monkeypatch):
    import suture.pipeline.core.layers as layers

    monkeypatch.setattr(layers, "write_textures", lambda *a, **k: 1 / 0)
    import suture.cli.commands as commands

    monkeypatch.setattr(commands, "write_asset_dir", lambda *a, **k: 1 / 0)
    r = run("ingest", fixtures / "torus.glb", "-o", tmp_path / "a")
    assert r.code == 4
    assert (
        r.err
        == "suture: internal error: ZeroDivisionError: division by zero (run with --debug for the traceback)\n"
    )


def test_usage_errors_exit_2(fixtures, tmp_path, run):
    assert run("ingest", fixtures / "torus.glb").code == 2  # missing -o
    r = run("convert", fixtures / "torus.glb", tmp_path / "x.fbx")
    assert r.code == 2 and "unsupported output format '.fbx'" in r.err
    assert run("unwrap", tmp_path, "--resolution", "3").code == 2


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


def test_unwrap_skips_meshes_with_uvs_unless_forced(fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", fixtures / "demo" / "scene.glb", "-o", a).code == 0
    r = run("unwrap", a, "--json", "--resolution", "256")
    rep = json.loads(r.out)
    assert [m["mesh"] for m in rep["meshes"]] == ["/scene/Geom/capsule/capsule"]
    assert rep["skipped"] == ["/scene/Geom/torus/torus"]
    assert rep["meshes"][0]["charts"] > 1 and 1.0 <= rep["meshes"][0]["l2_stretch"] < 1.5
    r = run("unwrap", a)  # every mesh has UVs now
    assert r.code == 0 and "nothing to unwrap" in r.out
    rep = json.loads(run("unwrap", a, "--force", "--json", "--resolution", "256").out)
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


def test_validate_exit_codes(fixtures, tmp_path, run):
    assert run("ingest", fixtures / "torus.glb", "-o", tmp_path / "a").code == 0
    r = run("validate", tmp_path / "a", "--json")
    assert r.code == 0 and json.loads(r.out)["ok"] is True
    bad = tmp_path / "bad.usda"
    bad.write_text(
        '#usda 1.0\ndef Mesh "M" {\n point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0,1,2]\n texCoord2f[] primvars:st = [(0,0)] (interpolation = "faceVarying")\n}\n'
    )
    r = run("validate", bad)
    assert r.code == 1
    assert "/M.primvars:st: 1 values for 3 faceVarying elements" in r.out
    assert "MissingDefaultPrim" in r.out


def test_demo(tmp_path, run):
    out = tmp_path / "demo"
    r = run("demo", out)
    assert r.code == 0, r.err
    for line in ("ingest ", "unwrap ", "inspect ", "validate ok", "export "):
        assert line in r.out
    assert (out / "scene.glb").is_file() and (out / "scene.usdz").is_file()
    assert (out / "asset" / "uv.usdc").is_file() and (
        out / "asset" / "textures" / "capsule_field.png"
    ).is_file()
    assert run("demo", out).code == 2
    assert run("demo", out, "--force").code == 0


def test_version(run):
    r = run("--version")
    assert r.code == 0 and "0.1.0" in r.out


def test_cli_group_lists_every_command():
    assert set(COMMANDS) <= set(cli.commands)
    assert {"bind", "deform", "influence"} <= set(cli.commands["cage"].commands)


@pytest.mark.parametrize(
    "command, schema", [("inspect", "inspect"), ("validate", "validate"), ("unwrap", "unwrap")]
)
def test_json_reports_match_their_schemas(fixtures, tmp_path, run, command, schema):
    from importlib import resources

    import jsonschema

    a = tmp_path / "a"
    assert run("ingest", fixtures / "demo" / "scene.glb", "-o", a).code == 0
    r = run(command, a, "--json")
    assert r.code == 0, r.err
    spec = json.loads((resources.files("suture.schemas") / f"{schema}.schema.json").read_text())
    jsonschema.validate(json.loads(r.out), spec)


def test_more_reports_match_their_schemas(fixtures, tmp_path, run):
    from importlib import resources

    import jsonschema

    def schema(name):
        return json.loads((resources.files("suture.schemas") / f"{name}.schema.json").read_text())

    r = run("seams", "measure", fixtures / "torus.glb", "--json")
    jsonschema.validate(json.loads(r.out), schema("seams_measure"))
    for mode in ("reference", "irender"):
        r = run("render", fixtures / "torus.glb", "-o", tmp_path / f"{mode}.png", "--mode", mode, "--width", "24", "--height", "20",
                "--shadow-samples", "2", "--ao-samples", "2", "--json")  # fmt: skip
        assert r.code == 0, r.err
        jsonschema.validate(json.loads(r.out), schema("render_stats"))
