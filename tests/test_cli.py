"""The command line as scripts use it: outputs, exit codes, one-line errors, --force, --json."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest
from suture.cli.app import cli
from suture.pipeline import ingest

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
    "empty_mesh.gltf": "no meshes in file",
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


@pytest.mark.parametrize("name", ["draco.gltf", "meshopt.gltf"])
def test_compression_declared_but_unused_loads(fixtures, tmp_path, run, name):
    """Both used to be refused; a file that requires the extension on plain data now reads."""
    r = run("ingest", fixtures / "malformed" / name, "-o", tmp_path / "out")
    assert r.code == 0 and "1 meshes, 1 triangles" in r.out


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


def test_points_with_triangles_are_both_kept(fixtures, tmp_path, run):
    cases = (("points_and_triangles.gltf", 1, [(1, 2)]), ("points_only.gltf", 0, [(0, 3)]))
    for name, meshes, curves in cases:  # a 3-point LINES primitive draws one segment
        r = run("ingest", fixtures / "malformed" / name, "-o", tmp_path / name)
        assert r.code == 0 and r.err == ""
        assert f"({meshes} meshes, {meshes} triangles" in r.out
        a = ingest.load(tmp_path / name / "asset.usda")
        assert [(c.mode, len(c.points)) for c in a.curves] == curves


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
    import suture.pipeline.ingest.stage as ingest_stage

    monkeypatch.setattr(ingest_stage, "write_asset_dir", lambda *a, **k: 1 / 0)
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


def test_demo(tmp_path, run):
    out = tmp_path / "demo"
    r = run("demo", out)
    assert r.code == 0, r.err
    for line in ("ingest ", "unwrap ", "inspect ", "validate ok", "export "):
        assert line in r.out
    (render,) = [line for line in r.out.splitlines() if line.startswith("render ")]
    psnr = json.loads((out / "render" / "compare.json").read_text())["psnr"]
    assert ("identical images" if psnr is None else f"PSNR {psnr} dB") in render
    assert "None" not in render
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
    import click

    ctx = click.Context(cli)
    assert set(COMMANDS) <= set(cli.list_commands(ctx))
    assert {"bind", "deform", "influence"} <= set(cli.get_command(ctx, "cage").commands)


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
    r = run("render", fixtures / "torus.glb", "-o", tmp_path / "passes.png", "--mode", "irender", "--passes", "3",
            "--width", "33", "--height", "33", "--shadow-samples", "2", "--ao-samples", "2", "--json")  # fmt: skip
    stats = json.loads(r.out)
    assert (
        r.code == 0 and "lighting_interpolated" in stats["per_pass"][-1] and "cpu_seconds" in stats
    )
    jsonschema.validate(stats, schema("render_stats"))


def test_option_errors_name_the_flag(fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", fixtures / "torus.glb", "-o", a).code == 0
    r = run("render", a, "-o", tmp_path / "x.png", "--passes", "9")
    assert r.code == 2 and r.err == "suture: error: --passes must be 1..5 or auto, not '9'\n"
    r = run("render", a, "-o", tmp_path / "x.png", "--view", "orbit:nan")
    assert r.code == 2 and "--view orbit:K takes an angle in degrees, not 'nan'" in r.err
    for flag, value, message in (
        ("--fov", "nan", "--fov must lie strictly between 0 and 180 degrees, not nan"),
        ("--background", "nan,0,0", "--background takes r,g,b(,a) in linear 0..1, not nan"),
        ("--background", "-5,2,1e9", "--background takes r,g,b(,a) in linear 0..1, not -5.0"),
        ("--distance", "nan", "--distance must be a positive number, not nan"),
        ("--time", "nan", "--time must be a finite time code, not nan"),
    ):
        r = run("render", a, "-o", tmp_path / "x.png", flag, value)
        assert r.code == 2 and r.err.startswith(f"suture: error: {message}"), r.err
        assert r.err.count("\n") == 1 and not (tmp_path / "x.png").exists()
    r = run("cage", "deform", a, "--pose", tmp_path / "p.usda", "-o", "../x.usda")
    assert r.code == 2 and "--output takes a layer file name ending in .usda or .usdc" in r.err


def test_json_failures_print_an_error_object(fixtures, tmp_path, run):
    r = run("inspect", fixtures / "malformed" / "bad_magic.glb", "--json")
    assert r.code == 3
    err = json.loads(r.out)["error"]
    assert err["code"] == 3 and err["file"] == str(fixtures / "malformed" / "bad_magic.glb")
    assert "bad magic" in err["message"]


def test_a_closed_stdout_is_not_an_error(fixtures):
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "suture.cli.main", "inspect", str(fixtures / "two_meshes.gltf")]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader went away before the report, as `| head -0` does
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and err == ""


@pytest.mark.parametrize(
    "code, status, err", [("None", 0, ""), ("3", 3, ""), ("'no good'", 1, "no good\n")]
)
def test_quick_exit_ends_as_sys_exit_does_after_the_atexit_handlers(tmp_path, code, status, err):
    """``cli.main.quick_exit``: sys.exit's status, stdout flushed, other threads waited for and
    the atexit handlers run, without the interpreter's teardown."""
    import subprocess
    import sys

    script = (
        "import atexit, threading, time\n"
        "from pathlib import Path\n"
        "from suture.cli.main import quick_exit\n"
        f"out = Path({str(tmp_path)!r})\n"
        "atexit.register(lambda: (out / 'atexit').write_text('ran'))\n"
        "threading.Thread(target=lambda: (time.sleep(0.3), (out / 'thread').write_text('done'))).start()\n"
        "from concurrent.futures import ThreadPoolExecutor\n"
        "pool = ThreadPoolExecutor(2)\n"  # left open: its idle workers end as at any exit
        "pool.submit(time.sleep, 0.1)\n"
        "print('buffered', end='')\n"
        f"quick_exit({code})\n"
        "print('not reached')\n"
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert (p.returncode, p.stdout, p.stderr) == (status, "buffered", err)
    assert (tmp_path / "atexit").read_text() == "ran"
    assert (tmp_path / "thread").read_text() == "done"


def test_a_validate_process_cleans_up_and_flushes_before_its_quick_exit(fixtures, tmp_path):
    """``suture validate`` ends by ``quick_exit``: its report on a pipe is whole, its exit code
    that of the result, and its temporary folders (the Khronos validator's scratch, the embedded
    textures') are gone."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from suture.pipeline.ingest.stage import ingest_file

    exe = Path(sys.executable).with_name("suture")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    ingest_file(fixtures / "torus.glb", tmp_path / "torus")  # its GLB exported into the scratch
    inputs = [str(tmp_path / "torus"), str(fixtures / "torus.glb"), str(tmp_path / "nothere.glb")]
    p = subprocess.run([exe, "validate", *inputs], capture_output=True, text=True, env=env,
                       timeout=300)  # fmt: skip
    assert p.returncode == 3, p.stderr
    lines = p.stdout.splitlines()
    assert [ln for ln in lines if not ln.startswith("  ")] == [
        f"{inputs[0]}: ok (0 errors, 1 warnings, 0 infos)",
        f"{inputs[1]}: ok (0 errors, 1 warnings, 0 infos)",
        f"{inputs[2]}: unreadable: no such file",
        "3 inputs: 0 failed, 1 unreadable; 0 errors, 2 warnings, 0 infos",
    ]
    assert list(scratch.iterdir()) == []
