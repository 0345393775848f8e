"""Start-up: what a command imports before it needs it, and suture's USD schema plugin registered
either through PXR_PLUGINPATH_NAME (pxr not imported yet) or through USD's plugin registry."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from suture.pipeline.core import schemas

# a layer whose prim applies one of suture's API schemas: the schema's fallbacks show only when
# the plugin is registered
LAYER = """#usda 1.0
def Mesh "M" (
    prepend apiSchemas = ["SutureClusterAPI"]
)
{
}
"""
CHECK_STAGE = (
    "from pxr import Usd\n"
    "stage = Usd.Stage.Open(sys.argv[1])\n"
    "prim = stage.GetPrimAtPath('/M')\n"
    "attr = prim.GetAttribute('suture:cluster:count')\n"
    "print(json.dumps({'pxr_first': pxr_first, 'env': os.environ.get('PXR_PLUGINPATH_NAME'),\n"
    "  'has_api': prim.HasAPI('SutureClusterAPI'), 'count': attr.Get() if attr else None,\n"
    "  'typed': bool(Usd.SchemaRegistry().FindAppliedAPIPrimDefinition('SutureAssetAPI'))}))\n"
)


def _python(script: str, *args: str, env: dict[str, str] | None = None) -> str:
    p = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True,
                       env=env, timeout=120)  # fmt: skip
    assert p.returncode == 0, p.stderr
    return p.stdout


def _env(**extra: str) -> dict[str, str]:
    """This environment without the plugin path this test process itself set up."""
    env = {k: v for k, v in os.environ.items() if k != schemas.PLUGIN_PATH}
    return env | extra


@pytest.fixture
def layer(tmp_path) -> Path:
    p = tmp_path / "clustered.usda"
    p.write_text(LAYER)
    return p


def test_schemas_register_through_the_plugin_path_before_pxr_is_imported(layer, tmp_path):
    other = tmp_path / "other_plugins"  # a user's own plugin folder is kept, after suture's
    script = (
        "import json, os, sys\n"
        "import suture.pipeline\n"
        "pxr_first = any(m == 'pxr' or m.startswith('pxr.') for m in sys.modules)\n"
        "suture.pipeline.core.schemas.register()\n" + CHECK_STAGE  # again: once per process
    )
    out = json.loads(_python(script, str(layer), env=_env(PXR_PLUGINPATH_NAME=str(other))))
    folder = str(Path(schemas._folder()))
    assert out == {"pxr_first": False, "env": f"{folder}{os.pathsep}{other}", "has_api": True,
                   "count": 0, "typed": True}  # fmt: skip


def test_schemas_register_with_usd_when_pxr_was_imported_first(layer):
    script = (
        "import json, os, sys\n"
        "from pxr import Usd\n"
        "pxr_first = 'pxr' in sys.modules\n"
        "import suture.pipeline\n" + CHECK_STAGE
    )
    out = json.loads(_python(script, str(layer), env=_env()))
    assert out == {"pxr_first": True, "env": None, "has_api": True, "count": 0, "typed": True}


def test_without_registering_the_schema_is_unknown(layer):
    """The two tests above can fail: USD alone does not know suture's schemas."""
    script = "import json, os, sys\npxr_first = None\n" + CHECK_STAGE
    out = json.loads(_python(script, str(layer), env=_env()))
    assert out["has_api"] is False and out["count"] is None and out["typed"] is False


COMMAND = (  # suture ARGV in-process; its last line of stdout: the modules of WATCH (pxr) imported
    "import atexit, json, os, sys\n"
    "if sys.argv[1] == 'pxr-first':\n"
    "    from pxr import Usd, UsdGeom\n"
    "watch = os.environ.get('WATCH', 'pxr').split(',')\n"
    "def watched(m):\n"
    "    return any(m == w or m.startswith(w + '.') for w in watch)\n"
    "atexit.register(lambda: print(json.dumps(sorted(m for m in sys.modules if watched(m)))))\n"
    "sys.argv = ['suture', *sys.argv[2:]]\n"
    "from suture.cli.main import main\n"
    "main()\n"
)


@pytest.mark.parametrize("name", ["torus.glb", "two_meshes.gltf", "no_uv.obj", "quad.ply"])
def test_a_mesh_file_renders_without_importing_pxr(fixtures, tmp_path, name):
    """``suture render MESH`` ingests the file in memory: no USD stage, so no pxr; its image is
    the one a process that had imported pxr renders."""
    images = {}
    for order in ("plain", "pxr-first"):
        out = tmp_path / f"{order}.png"
        args = ["render", str(fixtures / name), "-o", str(out), "--width", "17", "--height", "17"]
        printed = _python(COMMAND, order, *args, "-q", env=_env())
        modules = json.loads(printed)  # what the atexit hook printed
        if order == "plain":
            assert modules == []
        else:
            assert "pxr.Usd" in modules
        images[order] = out.read_bytes()
    assert images["plain"] == images["pxr-first"]
    assert images["plain"][:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, outputs",
    [
        (["export", "torus.glb", "-o", "OUT/t.gltf", "-q"], ["t.gltf", "t.bin", "torus_field.png"]),
        (["convert", "torus.glb", "OUT/t.obj", "-q"], ["t.obj", "t.mtl", "torus_field.png"]),
        (["convert", "two_meshes.gltf", "OUT/m.glb", "-q"], ["m.glb"]),
        (["inspect", "torus.glb", "--json"], []),
    ],
)
def test_mesh_file_commands_import_no_pxr(fixtures, tmp_path, args, outputs):
    """Exporting, converting and inspecting a mesh file into a mesh format needs no USD: nothing of
    pxr is imported, and the files and report are those of a process that had imported it."""
    results = {}
    for order in ("plain", "pxr-first"):
        out = tmp_path / order
        out.mkdir()
        argv = [a.replace("OUT", str(out)) if "OUT" in a else a for a in args]
        argv[1] = str(fixtures / argv[1])
        *report, printed = _python(COMMAND, order, *argv, env=_env()).splitlines()
        modules = json.loads(printed)
        assert modules == [] if order == "plain" else "pxr.Usd" in modules
        results[order] = (report, {n: (out / n).read_bytes() for n in outputs})
    assert results["plain"] == results["pxr-first"]
    if args[0] == "inspect":
        assert json.loads("\n".join(results["plain"][0]))["triangles"] == 2304


def test_an_asset_folder_still_renders_through_usd(fixtures, tmp_path):
    """The USD branch imports what the mesh-file branch left out (pxr, the USD reader)."""
    from suture.pipeline.ingest.stage import ingest_file

    ingest_file(fixtures / "torus.glb", tmp_path / "torus")
    out = tmp_path / "folder.png"
    args = ["render", str(tmp_path / "torus"), "-o", str(out), "--width", "17", "--height", "17"]
    modules = json.loads(_python(COMMAND, "plain", *args, "-q", env=_env()))
    assert "pxr.Usd" in modules and "pxr.UsdGeom" in modules
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_viewing_an_asset_without_cage_bindings_imports_no_cage_stage(fixtures, tmp_path):
    """``suture view`` reads cage bindings only from an asset that has them: the cage stage's
    trimesh and manifold3d (a second of CPU) are not imported for one without."""
    from suture.pipeline.ingest.stage import ingest_file

    ingest_file(fixtures / "torus.glb", tmp_path / "torus")
    args = ["view", str(tmp_path / "torus"), "-o", str(tmp_path / "v.html"), "-q"]
    *_, printed = _python(
        COMMAND, "plain", *args, env=_env(WATCH="trimesh,manifold3d,pxr")
    ).splitlines()
    modules = json.loads(printed)
    assert "pxr.Usd" in modules  # a USD asset
    assert [m for m in modules if not m.startswith("pxr")] == []
    assert (tmp_path / "v.html").read_bytes().startswith(b"<!doctype html>")


@pytest.mark.parametrize("width", [60, 80, 100])
def test_the_help_lists_each_command_as_its_own_help_would(width):
    """``suture --help`` writes the commands' lines from ``app.SUMMARIES``; they are what click
    writes from the imported commands' own help."""
    import click
    from suture.cli.app import COMMANDS, SUMMARIES, cli

    assert set(SUMMARIES) == set(COMMANDS)
    ctx = click.Context(cli)
    listed = []
    for fmt in (cli.format_commands, lambda c, f: click.Group.format_commands(cli, c, f)):
        formatter = click.HelpFormatter(width=width)
        fmt(ctx, formatter)
        listed.append(formatter.getvalue())
    assert listed[0] == listed[1]
    assert "  render    Render an asset on Embree" in listed[0]


# what a command-line start-up that needs no command imports of suture's CLI
CLI_ALONE = ["suture.cli", "suture.cli.app", "suture.cli.interrupt", "suture.cli.main", "suture.cli.progress"]  # fmt: skip


def test_the_help_imports_no_command():
    out = _python(COMMAND, "plain", "--help", env=_env(WATCH="suture.cli,numpy,pxr,trimesh,scipy"))
    usage, imported = out.rsplit("\n", 2)[:2]
    assert "Commands:" in usage
    assert json.loads(imported) == CLI_ALONE


def test_deforming_and_showing_a_stored_binding_import_no_trimesh(tmp_path, run):
    """``cage deform`` and ``cage influence`` read the binding ``cage bind`` stored: the rig's
    checks (trimesh, manifold3d: 0.9 s of start-up) are not run, so neither is imported."""
    from pxr import Usd, UsdGeom, Vt

    from tests.test_cages_rig import hexa
    from tests.test_cages_stage import setup

    a, _, _, (vb, _) = setup(tmp_path)
    assert run("cage", "bind", a, "--cages", tmp_path / "rig.usda", "-q").code == 0
    pose = Usd.Stage.CreateNew(str(tmp_path / "pose.usda"))
    for name, v in (("A", hexa((0, 0, 0), (1, 1, 1))[0]), ("B", vb)):
        pts = (v + [0.25, 0.0, 0.0]).astype("float32")
        UsdGeom.Mesh.Define(pose, f"/{name}").GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    pose.Save()
    env = _env(WATCH="trimesh,manifold3d")
    for args in (["deform", str(a), "--pose", str(tmp_path / "pose.usda")], ["influence", str(a)]):
        assert json.loads(_python(COMMAND, "plain", "cage", *args, "-q", env=env)) == []
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    layers = list(stage.GetRootLayer().subLayerPaths)
    assert layers[:3] == ["./influence.usda", "./deform.usdc", "./cage.usdc"]


@pytest.mark.parametrize("incomplete", ["", "c", "va", "--"])
def test_completion_offers_what_click_offers_from_the_imported_commands(incomplete):
    """A TAB after ``suture`` completes the commands from ``app.SUMMARIES`` with the short help
    click would give from each imported command, then the group's options."""
    import click
    from suture.cli.app import cli

    ctx = click.Context(cli)
    lazy = [(i.value, i.help) for i in cli.shell_complete(ctx, incomplete)]
    imported = [(i.value, i.help) for i in click.Group.shell_complete(cli, ctx, incomplete)]
    assert lazy == imported
    assert lazy != [] and all(v.startswith(incomplete) for v, _ in lazy)


def test_completing_a_command_name_imports_no_command():
    env = _env(WATCH="suture.cli,numpy", _SUTURE_COMPLETE="bash_complete", COMP_WORDS="suture ",
               COMP_CWORD="1")  # fmt: skip
    *items, imported = _python(COMMAND, "plain", env=env).splitlines()
    assert "plain,render" in items and "plain,validate" in items
    assert json.loads(imported) == CLI_ALONE
