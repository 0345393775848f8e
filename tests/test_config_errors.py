"""A bad suture.toml is bad input wherever it is read ([limits], [validate], [build]): exit 3, one
line naming the file and the key, no traceback; the same value given wrong on the command line
stays a usage error (exit 2)."""

from __future__ import annotations

import shutil

import pytest

from tests.build_inputs import FIXTURES, suture

TORUS = FIXTURES / "torus.glb"


def _one_line(r, config, problem: str) -> None:
    assert r.code == 3, r.err
    assert r.err == f"suture: error: {config}: {problem}\n"
    assert "Traceback" not in r.err


@pytest.mark.parametrize(
    ("toml", "problem"),
    [
        ("[limits]\nmax_cats = 1\n", "[limits] has unknown keys max_cats (known: max_file_bytes, max_json_bytes, max_json_depth, max_memory, max_texture_pixels, max_triangles)"),
        ("[limits]\nmax_memory = 0\n", "[limits] max_memory must be a positive integer, not 0"),
        ('[limits]\nmax_texture_pixels = "lots"\n', "[limits] max_texture_pixels: not a size: 'lots' (e.g. 8G, 512M or a number of bytes)"),
        ("[limits\n", "cannot read the configuration: Expected ']' at the end of a table declaration (at line 1, column 8)"),
    ],
)  # fmt: skip
def test_bad_limits_table_is_exit_3_for_every_command(tmp_path, toml, problem):
    config = tmp_path / "suture.toml"
    config.write_text(toml)
    for args in (("inspect", TORUS), ("validate", TORUS), ("convert", TORUS, tmp_path / "x.glb")):
        _one_line(suture(*args, cwd=tmp_path), config, problem)
    assert not (tmp_path / "x.glb").exists()


@pytest.mark.parametrize(
    ("toml", "problem"),
    [
        ('[validate]\nselect = ["nonsense"]\n', "[validate] select names no rule or category: 'nonsense'"),
        ("[validate]\nprofile = 3\n", "[validate] profile must be a str"),
        ("[validate]\ncolour = 3\n", "[validate] has no key 'colour' (keys: profile, select, extend-select, ignore, severity, thresholds, max-warnings, golden)"),
    ],
)  # fmt: skip
def test_bad_validate_table_is_exit_3(tmp_path, toml, problem):
    config = tmp_path / "suture.toml"
    config.write_text(toml)
    _one_line(suture("validate", TORUS, cwd=tmp_path), config, problem)
    other = tmp_path / "ci.toml"  # named with --config: the same
    shutil.copy(config, other)
    config.unlink()
    _one_line(suture("validate", TORUS, "--config", other, cwd=tmp_path), other, problem)


def _build_tree(tmp_path, table: str):
    (tmp_path / "in").mkdir()
    shutil.copy(FIXTURES / "no_uv.obj", tmp_path / "in" / "a.obj")
    config = tmp_path / "suture.toml"
    config.write_text(f'[build]\ninputs = ["in/*.obj"]\nstages = ["ingest", "unwrap"]\n{table}')
    return config


@pytest.mark.parametrize("dry", [(), ("--dry-run",)])
def test_bad_build_option_in_the_file_is_exit_3_and_on_the_command_line_exit_2(tmp_path, dry):
    config = _build_tree(tmp_path, "[build.options.unwrap]\nresolution = 3\n")
    r = suture("build", *dry, cwd=tmp_path)
    _one_line(r, config, "[build] options.unwrap.resolution must be 16..16384, not 3")
    assert suture("build", *dry, "-O", "unwrap.resolution=64", cwd=tmp_path).code == 0
    r = suture("build", *dry, "-O", "unwrap.resolution=2", cwd=tmp_path)  # the command line's
    assert (r.code, r.err) == (2, "suture: error: stage option unwrap.resolution must be 16..16384, not 2\n")  # fmt: skip


def test_bad_build_override_and_stages_in_the_file_are_exit_3(tmp_path):
    config = _build_tree(
        tmp_path, '[[build.override]]\nglob = "in/*"\n[build.override.options.unwrap]\ncolour = 1\n'
    )
    r = suture("build", "--dry-run", cwd=tmp_path)
    _one_line(r, config, "[[build.override]] 'in/*' options.unwrap.colour is not an option (choose from resolution, padding, bake_field, all_meshes)")  # fmt: skip
    config.write_text('[build]\ninputs = ["in/*.obj"]\nstages = ["ingest", "export:fbx"]\n')
    r = suture("build", cwd=tmp_path)
    _one_line(r, config, "[build] stages has 'export:fbx': export writes glb, gltf, usdz, usdc, usda, obj")  # fmt: skip
    r = suture("build", "--stages", "ingest,export:fbx", cwd=tmp_path)
    assert (r.code, r.err) == (2, "suture: error: --stages has 'export:fbx': export writes glb, gltf, usdz, usdc, usda, obj\n")  # fmt: skip
    config.write_text('[build]\ninputs = ["in/*.obj"]\nstages = ["unwrap"]\n')
    r = suture("build", cwd=tmp_path)
    _one_line(r, config, "[build] stages must start with ingest, not 'unwrap'")
