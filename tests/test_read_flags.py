"""Every command that reads an asset follows the path rules the same way: a layer outside the
asset's folder is refused (exit 3, one line naming the layer and --allow-external) unless the
command is given --allow-external, and a missing texture is an error unless --allow-missing, which
every such command takes (its hint never names a flag the command lacks)."""

from __future__ import annotations

import json
import shutil
from importlib import resources

import jsonschema
import pytest
from suture.cli.app import cli

from tests.conftest import FIXTURES
from tests.test_cages_stage import setup as cage_setup

EXTRA = '#usda 1.0\n(\n)\nover "capsule" (\n    doc = "from outside the asset"\n)\n{\n}\n'

# command line after the asset; {out} is a fresh output path beside it
COMMANDS = {
    "export": ["-o", "{out}.glb"],
    "inspect": [],
    "unwrap": [],
    "seams build": [],
    "seams measure": [],
    "seams bake": [],
    "seams simulate": ["-o", "{out}.png", "--steps", "2"],
    "cluster": ["--viewpoints", "8"],
    "render": ["-o", "{out}.png", "--width", "9", "--height", "9"],
    "render --compare": ["-o", "{out}", "--width", "9", "--height", "9", "--compare"],
    "view": ["-o", "{out}.html"],
}


@pytest.fixture(scope="module")
def ingested(tmp_path_factory):
    """The capsule ingested once: a textured asset folder."""
    from click.testing import CliRunner

    folder = tmp_path_factory.mktemp("ingested") / "capsule"
    gltf = FIXTURES / "capsule" / "capsule.gltf"
    r = CliRunner().invoke(cli, ["ingest", str(gltf), "-o", str(folder)], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    return folder


def _schema(name: str) -> dict:
    return json.loads((resources.files("suture.schemas") / f"{name}.schema.json").read_text())


def _escaping(tmp_path, ingested):
    """A copy of the asset whose root layer also sublayers ../extra.usda."""
    asset = tmp_path / "in" / "capsule"
    shutil.copytree(ingested, asset)
    (tmp_path / "in" / "extra.usda").write_text(EXTRA)
    root = asset / "asset.usda"
    text = root.read_text()
    assert "@./geom.usdc@" in text
    root.write_text(text.replace("@./geom.usdc@", "@../extra.usda@,\n        @./geom.usdc@"))
    return asset


def _args(command: str, asset, out) -> list[str]:
    words = command.split()
    flags = [a.format(out=out) for a in COMMANDS[command]]
    return [*(w for w in words if not w.startswith("--")), str(asset), *flags]


def _refused(r, named) -> None:
    assert r.code == 3, (r.code, r.err)
    assert r.err.count("\n") == 1 and "Traceback" not in r.err
    assert r.err.startswith(f"suture: error: {named}: layer '../extra.usda' escapes")
    assert "use --allow-external" in r.err


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_outside_layer_refused_then_read_with_allow_external(tmp_path, ingested, run, command):
    asset = _escaping(tmp_path, ingested)
    before = {p: p.read_bytes() for p in asset.rglob("*") if p.is_file()}
    out = tmp_path / "out"
    _refused(run(*_args(command, asset, out)), asset / "asset.usda")
    assert not list(tmp_path.glob("out*"))
    assert {p: p.read_bytes() for p in asset.rglob("*") if p.is_file()} == before  # untouched
    r = run(*_args(command, asset, out), "--allow-external")
    assert r.code == 0, r.err


def test_cage_commands_refuse_an_outside_layer_without_allow_external(tmp_path, run):
    asset, _, _, _ = cage_setup(tmp_path)
    (tmp_path / "extra.usda").write_text(EXTRA.replace("capsule", "bar"))
    root = asset / "asset.usda"
    root.write_text(root.read_text().replace("@./geom.usdc@", "@../extra.usda@, @./geom.usdc@"))
    rig = tmp_path / "rig.usda"
    _refused(run("cage", "bind", asset, "--cages", rig), root)
    assert not (asset / "cage.usdc").exists()
    assert run("cage", "bind", asset, "--cages", rig, "--allow-external").code == 0
    # the rig itself as the pose: every cage at rest
    _refused(run("cage", "deform", asset, "--pose", rig), root)
    assert run("cage", "deform", asset, "--pose", rig, "--allow-external").code == 0
    _refused(run("cage", "influence", asset), root)
    r = run("cage", "influence", asset, "--allow-external", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["meshes"]


def test_render_missing_texture_needs_allow_missing_and_warns(tmp_path, ingested, run):
    asset = tmp_path / "capsule"
    shutil.copytree(ingested, asset)
    (texture,) = (asset / "textures").iterdir()
    texture.unlink()
    args = ("render", asset, "-o", tmp_path / "r.png", "--width", 9, "--height", 9)
    r = run(*args)
    assert r.code == 3 and r.err.count("\n") == 1, r.err
    assert f"missing texture file './textures/{texture.name}'" in r.err
    assert "--allow-missing" in r.err
    assert "--allow-missing" in run("render", "--help").out
    r = run(*args, "--allow-missing", "--json")
    assert r.code == 0, r.err
    assert texture.name in r.err and r.err.startswith(f"suture: warning: {asset}: ")
    stats = json.loads(r.out)
    assert any(texture.name in w for w in stats["warnings"])
    jsonschema.validate(stats, _schema("render_stats"))
    assert (tmp_path / "r.png").is_file()


def test_each_view_s_stats_match_the_schema(tmp_path, ingested, run):
    out, stats = tmp_path / "v_{view}.png", tmp_path / "v_{view}.json"
    r = run("render", ingested, "-o", out, "--stats", stats, "--view", "front", "--view", "iso",
            "--width", 9, "--height", 9)  # fmt: skip
    assert r.code == 0, r.err
    for view in ("front", "iso"):
        each = json.loads((tmp_path / f"v_{view}.json").read_text())
        assert each["view"] == view
        jsonschema.validate(each, _schema("render_stats"))


def test_the_python_api_refuses_outside_layers_by_default(tmp_path, ingested):
    from suture.pipeline.core.errors import InputError
    from suture.pipeline.core.read_options import ReadOptions
    from suture.pipeline.render.stage import RenderOptions, run

    asset = _escaping(tmp_path, ingested)
    with pytest.raises(InputError, match="escapes the input's folder"):
        run(asset, RenderOptions(width=4, height=4))
    image = run(asset, RenderOptions(width=4, height=4, read=ReadOptions(True))).image
    assert image.shape == (4, 4, 4)


def test_build_names_the_ingest_option_that_reads_a_refused_file(tmp_path, ingested, run):
    asset = _escaping(tmp_path, ingested)
    out = tmp_path / "out"
    r = run("build", asset, "-o", out, "--stages", "ingest", "-q")
    assert r.code == 1
    assert "escapes the input's folder (refused; ingest.allow_external = true reads it)" in r.err
    r = run(
        "build", asset, "-o", out, "--stages", "ingest", "-q", "-O", "ingest.allow_external=true"
    )
    assert r.code == 0, r.err
    # a texture missing from another copy: no option offered (the stages after ingest read it)
    other = tmp_path / "other" / "capsule"
    shutil.copytree(ingested, other)
    (texture,) = (other / "textures").iterdir()
    texture.unlink()
    r = run("build", other, "-o", tmp_path / "out2", "--stages", "ingest,seams", "-q")
    assert r.code == 1 and f"missing texture file './textures/{texture.name}'" in r.err, r.err
    assert "allow_missing" not in r.err and "allow-missing" not in r.err


@pytest.mark.parametrize("command", ["seams build", "seams measure", "seams bake", "view"])
def test_a_command_that_needs_the_texture_offers_no_allow_missing(tmp_path, ingested, run, command):
    asset = tmp_path / "capsule"
    shutil.copytree(ingested, asset)
    (texture,) = (asset / "textures").iterdir()
    texture.unlink()
    assert "--allow-missing" not in run(*command.split(), "--help").out
    extra = ["-o", str(tmp_path / "v.html")] if command == "view" else []
    r = run(*command.split(), asset, *extra)
    assert r.code == 3 and r.err.count("\n") == 1, r.err
    assert f"missing texture file './textures/{texture.name}'" in r.err
    assert "--allow-missing" not in r.err  # a hint names only a flag the command takes


def test_a_continuity_map_outside_the_asset_is_refused_without_allow_external(
    tmp_path, ingested, run
):
    asset = tmp_path / "in" / "capsule"
    shutil.copytree(ingested, asset)
    assert run("seams", "build", asset).code == 0, "the map to move"
    maps = tmp_path / "in" / "maps"
    maps.mkdir()
    for p in (asset / "textures").glob("*.capsule.*"):
        p.rename(maps / p.name)
    layer = asset / "seams.usda"
    text = layer.read_text()
    assert "@./textures/capsule_field.capsule.table.json@" in text
    layer.write_text(
        text.replace("@./textures/capsule_field.capsule.", "@../maps/capsule_field.capsule.")
    )
    args = ("render", asset, "-o", tmp_path / "r.png", "--width", 9, "--height", 9, "--json")
    r = run(*args)
    assert r.code == 3 and r.err.count("\n") == 1, r.err
    assert "continuity map table '../maps/capsule_field.capsule.table.json'" in r.err
    assert "escapes the input's folder (refused; use --allow-external to read it)" in r.err
    r = run(*args, "--allow-external")
    assert r.code == 0, r.err
    assert json.loads(r.out)["textures"] == "continuity map"
    r = run("seams", "measure", asset)
    assert r.code == 3 and "continuity map table" in r.err, r.err
    assert run("seams", "measure", asset, "--allow-external").code == 0
