"""What a build's inputs expand to: globs, and folders given as they are (a suture asset folder is
one input, its asset.usda; any other folder stands for the asset folders and mesh files under it)."""

from __future__ import annotations

import json
import shutil

import pytest
from suture.pipeline.build.inputs import asset_names, discover
from suture.pipeline.core.errors import InputError
from suture.pipeline.validate.inputs import expand


@pytest.fixture
def tree(tmp_path, fixtures, run):
    root = tmp_path / "work"
    (root / "assets" / "sub").mkdir(parents=True)
    (root / "assets" / ".hidden").mkdir()
    shutil.copy(fixtures / "torus.glb", root / "assets" / "torus.glb")
    shutil.copy(fixtures / "cube.stl", root / "assets" / "sub" / "cube.stl")
    shutil.copy(fixtures / "cube.stl", root / "assets" / ".hidden" / "cube.stl")
    assert run("ingest", fixtures / "quad.ply", "-o", root / "assets" / "quad").code == 0
    (root / "assets" / "notes.txt").write_text("not an asset")
    return root


def test_a_folder_stands_for_the_assets_under_it(tree):
    paths = discover(("assets",), tree)
    rel = [p.relative_to(tree.resolve()).as_posix() for p in paths]
    # the asset folder once (its geom.usdc is one of its layers, not an input), hidden ones skipped
    assert rel == ["assets/quad/asset.usda", "assets/sub/cube.stl", "assets/torus.glb"]
    assert asset_names(paths, tree) == ["assets/quad", "assets/sub/cube", "assets/torus"]
    # the same inputs validate reads from that folder
    found = {p.resolve() for p in expand([tree / "assets"])}
    assert found == {(tree / "assets" / "quad").resolve(), *paths[1:]}


def test_an_asset_folder_is_its_root_layer(tree):
    (path,) = discover(("assets/quad",), tree)
    assert path == (tree / "assets" / "quad" / "asset.usda").resolve()
    assert asset_names([path], tree) == ["assets/quad"]
    assert asset_names([path], tree / "elsewhere") == ["quad"]  # outside the root: its own name


def test_a_missing_path_is_named(tree):
    with pytest.raises(InputError, match="no such file") as e:
        discover(("nope",), tree)
    assert e.value.path == str(tree / "nope")


def test_build_of_a_folder(tree, run, monkeypatch):
    monkeypatch.chdir(tree)  # the build's root
    r = run("build", "assets", "-o", "out", "--stages", "ingest", "--json", "-q")
    assert r.code == 0, r.err
    built = sorted((a["name"], a["source"], a["status"]) for a in json.loads(r.out)["assets"])
    assert built == [
        ("assets/quad", "assets/quad/asset.usda", "built"),
        ("assets/sub/cube", "assets/sub/cube.stl", "built"),
        ("assets/torus", "assets/torus.glb", "built"),
    ]
    assert (tree / "out" / "assets" / "quad" / "asset" / "asset.usda").is_file()


def test_names_stay_apart_or_the_clash_is_refused(tmp_path):
    from suture.pipeline.core.errors import UsageError

    r = tmp_path
    # an asset folder and a sibling layer of its name; a folder outside the root
    assert asset_names([r / "a" / "asset.usda", r / "a.usda"], r) == ["a/asset_usda", "a_usda"]
    ext = tmp_path.parent / "ext"
    assert asset_names([ext / "a" / "cube.stl", ext / "b" / "cube.stl"], r) == ["a/cube", "b/cube"]
    assert asset_names([ext / "oak" / "asset.usda"], r) == ["oak"]
    with pytest.raises(UsageError, match="would both build into 'cube_stl'"):
        asset_names([r / "cube.stl", ext / "cube.stl"], r)


def test_an_empty_folder_matches_nothing(tmp_path):
    from suture.pipeline.core.errors import UsageError

    (tmp_path / "empty").mkdir()
    with pytest.raises(UsageError, match="no mesh file matches empty"):
        discover(("empty",), tmp_path)


def test_a_malformed_usd_among_good_inputs_fails_alone(tree, run, monkeypatch):
    (tree / "assets" / "broken.usda").write_text('#usda 1.0\ndef Xform "A" {\n')
    monkeypatch.chdir(tree)
    r = run("build", "assets", "-o", "out", "--stages", "ingest", "--json", "-q")
    assert r.code == 1, r.err
    status = {a["name"]: a["status"] for a in json.loads(r.out)["assets"]}
    assert status == {"assets/broken": "failed", "assets/quad": "built", "assets/sub/cube": "built",
                      "assets/torus": "built"}  # fmt: skip
    assert "internal error" not in r.err
