"""The stages on assets real files make: an asset of points and lines only (glTF primitive modes 0-3)
is refused by the stages that need triangles, as `view` refused it, instead of an internal error or a
binding of nothing; after `seams build` and `seams bake` the stored map is the artist texture's and
validates as current (a changed artist texture still makes it stale); a bake of a KTX2-textured
asset exports the baked PNG, not the KTX2 it replaced."""

from __future__ import annotations

import json
import struct

import numpy as np
from suture.pipeline.core.images import read_image, write_image

from tests.test_ingest_ktx2 import _box

POINTS = (
    "assimp/test/models/glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/Mesh_PrimitiveMode_00.gltf"
)


def test_points_only_assets_are_refused_by_the_triangle_stages(corpus, fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", corpus / POINTS, "-o", a).code == 0
    r = run("cluster", a)
    assert r.code == 3 and "no triangle meshes to cluster" in r.err
    r = run("render", a, "-o", tmp_path / "r.png", "--width", "8", "--height", "8")
    assert r.code == 3 and "no triangle meshes to render" in r.err
    r = run("cage", "bind", a, "--cages", fixtures / "cages" / "prism4.usda")
    assert r.code == 3 and "no meshes to bind" in r.err
    assert not (a / "cage.usdc").exists()


def test_a_baked_asset_validates_its_map_against_the_artists_texture(fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", fixtures / "torus.glb", "-o", a).code == 0
    assert run("seams", "build", a).code == 0
    assert run("seams", "bake", a).code == 0
    r = run("validate", a, "--select", "suture/continuity-map-current")
    assert r.code == 0, r.out
    # the artist's texture edited after the bake: the map is stale again
    artist = next(p for p in (a / "textures").glob("*.png") if "_baked" not in p.name)
    img = read_image(artist)
    img[:8, :8] = 1 - img[:8, :8]
    write_image(artist, img)
    r = run("validate", a, "--select", "suture/continuity-map-current")
    assert r.code == 1 and "stale: the texture changed since the map was built" in r.out


def test_a_bake_of_a_ktx2_texture_exports_the_baked_png(corpus, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", _box(corpus, tmp_path / "src", "2d_rgba8"), "-o", a).code == 0
    assert run("seams", "build", a).code == 0
    assert run("seams", "bake", a).code == 0
    assert run("export", a, "-o", tmp_path / "a.glb").code == 0
    data = (tmp_path / "a.glb").read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    doc = json.loads(data[20 : 20 + n])
    assert [img["mimeType"] for img in doc["images"]] == ["image/png"]
    assert "KHR_texture_basisu" not in doc.get("extensionsUsed", [])
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    start = 20 + n + 8 + view.get("byteOffset", 0)
    png = data[start : start + view["byteLength"]]
    baked = next((a / "textures").glob("*_baked.png")).read_bytes()
    assert png == baked
    assert np.asarray(read_image(next((a / "textures").glob("*_baked.png")))).size
