"""glTF extensions suture does not interpret travel through USD and come back on export, the
textures they name included (listed in ``suture:gltfTextures`` so packaging and path rules see
them), with their samplers: a material's KHR_materials_sheen, a primitive's EXT_mesh_features."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
from pxr import Usd
from suture.pipeline import ingest
from suture.pipeline.core.images import read_image, read_texture
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import GltfBuilder, khronos

SHEEN = "draco/testdata/KhronosSampleModels/SheenCloth/glTF_Binary/SheenCloth.glb"
FEATURES = "gltf-transform/FeatureIdTexture.gltf"


def _image(doc: dict, folder: Path, texture: int) -> np.ndarray:
    uri = doc["images"][doc["textures"][texture]["source"]]["uri"]
    return read_image(folder / uri)


def test_sheen_textures_survive_usd(corpus, tmp_path):
    src = corpus / SHEEN
    a = ingest.load(src)
    sheen = a.materials[0].extensions["KHR_materials_sheen"]
    # the transform is baked into the UV set that every slot reads, so it leaves the sheen infos
    assert "extensions" not in sheen["sheenColorTexture"]
    want = read_texture(a.textures[sheen["sheenColorTexture"]["index"]])
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    mat = next(p for p in stage.Traverse() if p.GetTypeName() == "Material")
    assert [p.path for p in mat.GetAttribute("suture:gltfTextures").Get()] == [
        "./textures/image_3.png"
    ]
    for out in (tmp_path / "gltf" / "cloth.gltf", tmp_path / "usdz" / "cloth.gltf"):
        out.parent.mkdir()
        if out.parent.name == "usdz":  # through a package: the texture is packed with it
            usdz = tmp_path / "cloth.usdz"
            export_file(asset, usdz)
            assert "textures/image_3.png" in zipfile.ZipFile(usdz).namelist()
            export_file(usdz, out)
        else:
            export_file(asset, out)
        doc = json.loads(out.read_text())
        ext = doc["materials"][0]["extensions"]["KHR_materials_sheen"]
        assert ext["sheenColorFactor"] == [1, 1, 1] and ext["sheenRoughnessFactor"] == 1
        for key in ("sheenColorTexture", "sheenRoughnessTexture"):
            assert set(ext[key]) == {"index", "texCoord"}
            assert np.array_equal(_image(doc, out.parent, ext[key]["index"]), want)
        assert "KHR_materials_sheen" in doc["extensionsUsed"]
        rep = khronos(out)
        assert rep["errors"] == 0 and rep["warnings"] == 0, rep


def test_feature_id_texture_survives_usd(corpus, tmp_path):
    src = corpus / FEATURES
    source = json.loads(src.read_text())
    (want_ids,) = source["meshes"][0]["primitives"][0]["extensions"]["EXT_mesh_features"][
        "featureIds"
    ]
    a = ingest.load(src)
    want = read_texture(a.textures[1])  # the feature-id image
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    out = tmp_path / "out" / "features.gltf"
    out.parent.mkdir()
    export_file(asset, out)
    doc = json.loads(out.read_text())
    (got_ids,) = doc["meshes"][0]["primitives"][0]["extensions"]["EXT_mesh_features"]["featureIds"]
    tex = got_ids.pop("texture")
    assert tex == {"index": tex["index"], "texCoord": 0, "channels": [0]}
    assert got_ids == {"featureCount": 4}
    assert np.array_equal(_image(doc, out.parent, tex["index"]), want)
    # feature ids are looked up, not filtered: the source's nearest sampler goes with them
    sampler = doc["samplers"][doc["textures"][tex["index"]]["sampler"]]
    assert (sampler["magFilter"], sampler["minFilter"]) == (9728, 9728)
    assert want_ids["featureCount"] == 4
    rep = khronos(out)
    assert rep["errors"] == 0 and rep["codes"] <= khronos(src)["codes"]


def test_feature_id_attribute_is_written_once(corpus, tmp_path):
    """Cluster-style feature ids (an attribute) are interpreted: the export writes the extension
    once from the ids it carries."""
    src = corpus / "gltf-transform/FeatureIdAttribute.gltf"
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    out = tmp_path / "out.gltf"
    export_file(asset, out)
    doc = json.loads(out.read_text())
    prim = doc["meshes"][0]["primitives"][0]
    assert prim["extensions"] == {
        "EXT_mesh_features": {"featureIds": [{"attribute": 0, "featureCount": 4}]}
    }
    assert "_FEATURE_ID_0" in prim["attributes"]


def test_unknown_primitive_extension_and_extras_travel(tmp_path):
    b = GltfBuilder()
    pos = b.accessor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), minmax=True)
    idx = b.accessor(np.array([0, 1, 2]), 5123)
    prim = {
        "attributes": {"POSITION": pos},
        "indices": idx,
        "extensions": {"EXT_suture_test": {"level": 3, "tags": ["a", "b"]}},
    }
    b.add("meshes", {"name": "tri", "primitives": [prim], "extras": {"lod": 0}})
    b.doc["scenes"][0]["nodes"].append(b.add("nodes", {"mesh": 0}))
    b.doc["extensionsUsed"] = ["EXT_suture_test"]
    src = b.save(tmp_path / "tri.gltf")
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    for out in (tmp_path / "out.gltf", tmp_path / "out.usda"):
        export_file(asset, out)
    again = ingest.load(tmp_path / "out.usda")  # a self-contained USD of the asset
    (m,) = again.meshes
    assert m.extensions == {"EXT_suture_test": {"level": 3, "tags": ["a", "b"]}}
    doc = json.loads((tmp_path / "out.gltf").read_text())
    assert doc["meshes"][0]["primitives"][0]["extensions"] == prim["extensions"]
    assert doc["meshes"][0]["extras"] == {"lod": 0}
    assert doc["extensionsUsed"] == ["EXT_suture_test"]
