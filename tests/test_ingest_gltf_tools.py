"""glTF as tools write it, beyond one scene of one material model: several scenes (what the
selected one does not reach is not drawn), animations of another scene's nodes, the
specular-glossiness materials of older Sketchfab and Substance exports, file names a URI must
escape, positions past float32, an embedded image that does not decode, and a parser's error that
quotes a whole data URI."""

from __future__ import annotations

import base64
import json

import numpy as np
from suture.pipeline import ingest
from suture.pipeline.core.images import write_image

TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
B64 = "data:application/octet-stream;base64," + base64.b64encode(TRI.tobytes()).decode()


def _doc(**extra) -> dict:
    """Meshes 0 and 1 (the same triangle); node 0 draws mesh 0, node 1 (at x = 100) mesh 1."""
    doc = {
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}, {"nodes": [1]}],
        "scene": 0,
        "nodes": [{"mesh": 0}, {"mesh": 1, "translation": [100, 0, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}] * 2,
        "buffers": [{"byteLength": 36, "uri": B64}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]}
        ],
    }  # fmt: skip
    doc.update(extra)
    return doc


def _write(path, doc):
    path.write_text(json.dumps(doc))
    return path


def test_only_the_selected_scene_is_drawn(tmp_path, run):
    a = ingest.load(_write(tmp_path / "s.gltf", _doc(scene=1)))
    assert len(a.meshes) == 1
    lo = min((a.placements(0)[0].T @ np.r_[p, 1])[:3][0] for p in a.meshes[0].points)
    assert lo == 100.0  # mesh 1 under node 1, not mesh 0 at the origin
    assert "1 mesh(es) not in scene 1: not read" in a.warnings
    doc = _doc(scenes=[{"nodes": [0]}, {"nodes": []}], scene=1)
    r = run("inspect", _write(tmp_path / "e.gltf", doc))
    assert r.code == 3 and "no meshes in scene 1 (the file's meshes are in others)" in r.err
    # no scenes at all: every mesh, as before
    doc = _doc()
    del doc["scenes"], doc["scene"]
    assert len(ingest.load(_write(tmp_path / "n.gltf", doc)).meshes) == 2


def test_an_animation_of_another_scenes_node_is_left_out(tmp_path):
    times = np.array([0, 1], np.float32)
    moves = np.array([[0, 0, 0], [1, 0, 0]], np.float32)
    blob = TRI.tobytes() + times.tobytes() + moves.tobytes()
    doc = _doc(
        buffers=[{"byteLength": len(blob),
                  "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        bufferViews=[{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 8},
                     {"buffer": 0, "byteOffset": 44, "byteLength": 24}],
        animations=[{"samplers": [{"input": 1, "output": 2}],
                     "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]}],
    )  # fmt: skip
    doc["accessors"] += [
        {"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
        {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"},
    ]  # fmt: skip
    a = ingest.load(_write(tmp_path / "a.gltf", doc))
    assert a.animations == []
    assert "not carried: 1 animation channel(s) targeting nodes outside the scene" in a.warnings


def test_specular_glossiness_reads_as_metal_rough(tmp_path, run):
    sg = {"diffuseFactor": [1, 0, 0, 1], "glossinessFactor": 0.25, "specularFactor": [1, 1, 1]}
    doc = _doc(
        materials=[{"name": "sg", "extensions": {"KHR_materials_pbrSpecularGlossiness": sg}}],
        extensionsUsed=["KHR_materials_pbrSpecularGlossiness"],
        extensionsRequired=["KHR_materials_pbrSpecularGlossiness"],
    )
    doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}] * 2
    a = ingest.load(_write(tmp_path / "g.gltf", doc))
    m = a.materials[0]
    assert (m.base_color_factor, m.metallic_factor, m.roughness_factor) == ((1, 0, 0, 1), 0, 0.75)
    assert m.extensions is None
    assert any("read as metal-rough" in w for w in a.warnings)
    assert run("export", tmp_path / "g.gltf", "-o", tmp_path / "g.glb").code == 0


def test_exported_uris_escape_what_a_uri_would_misread(tmp_path, run):
    """A texture named "50% a+b#c.png" is written as that file, its URI percent-encoded; a
    buffer beside an output named "x%41.gltf" does not read as "xA.bin"."""
    src = tmp_path / "src"
    src.mkdir()
    png = src / "50% a+b#c.png"
    write_image(png, np.random.default_rng(0).random((8, 8, 3), dtype=np.float32))
    (src / "q.mtl").write_text(f"newmtl m\nmap_Kd {png.name}\n")
    (src / "q.obj").write_text(
        "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n"
    )
    out = tmp_path / "out" / "x%41.gltf"
    out.parent.mkdir()
    assert run("export", src / "q.obj", "-o", out).code == 0
    doc = json.loads(out.read_text())
    assert doc["images"][0]["uri"] == "50%25%20a%2Bb%23c.png"
    assert doc["buffers"][0]["uri"] == "x_41.bin"
    assert (out.parent / png.name).read_bytes() == png.read_bytes()
    back = ingest.load(out)
    assert back.textures[0].path.name == png.name and len(back.meshes) == 1


def test_positions_past_float32_are_bad_input_for_the_renderer(tmp_path, run):
    doc = _doc()
    doc["nodes"][0]["translation"] = [1e39, 0, 0]
    r = run("render", _write(tmp_path / "f.gltf", doc), "-o", tmp_path / "f.png", "--width", "8",
            "--height", "8")  # fmt: skip
    assert r.code == 3
    assert "world-space positions of up to 1e+39 exceed float32's range" in r.err


def test_an_embedded_image_that_does_not_decode_names_its_file(tmp_path, run):
    uv = TRI[:, :2].tobytes()
    blob = TRI.tobytes() + uv
    doc = _doc(
        images=[{"uri": "data:image/png;base64," + base64.b64encode(b"not a png").decode()}],
        textures=[{"source": 0}],
        materials=[{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        buffers=[{"byteLength": len(blob),
                  "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        bufferViews=[{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
    )  # fmt: skip
    doc["accessors"].append({"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"})
    doc["meshes"] = [
        {"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}
    ] * 2
    src = _write(tmp_path / "i.gltf", doc)
    r = run("render", src, "-o", tmp_path / "i.png", "--width", "8", "--height", "8")
    assert r.code == 3
    line = r.err.strip().splitlines()[-1]
    assert line.startswith(f"suture: error: {src}: embedded image ")
    assert "suture-images" not in line


def test_an_error_quoting_a_long_line_stays_one_short_line(tmp_path, run):
    """An error naming what it read (an OBJ line of 5,000 characters) is one line of at most
    about 1,000 characters, its middle left out."""
    (tmp_path / "l.obj").write_text("v 0 0 " + "x" * 5000 + "\nf 1 1 1\n")
    r = run("inspect", tmp_path / "l.obj")
    assert r.code == 3
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 1100 and "characters left out" in lines[0]


def test_a_data_uri_longer_than_its_buffer_reads_its_first_bytes(tmp_path):
    """As the Khronos validator allows: the buffer is its byteLength first bytes (tinygltf wanted
    the lengths equal, and its error quoted the whole URI)."""
    blob = TRI.tobytes() + np.zeros(30_000, np.float32).tobytes()
    doc = _doc(buffers=[{"byteLength": 36, "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(blob).decode()}])  # fmt: skip
    a = ingest.load(_write(tmp_path / "d.gltf", doc))
    np.testing.assert_array_equal(a.meshes[0].points[a.meshes[0].triangles[0]], TRI)


def test_specular_glossiness_values_are_checked_and_clamped(tmp_path, run):
    def doc(sg):
        d = _doc(materials=[{"extensions": {"KHR_materials_pbrSpecularGlossiness": sg}}])
        d["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}] * 2
        return d

    r = run("inspect", _write(tmp_path / "bad.gltf", doc({"diffuseFactor": "red"})))
    assert r.code == 3 and "diffuseFactor must be 4 finite numbers" in r.err
    m = ingest.load(_write(tmp_path / "big.gltf", doc({"glossinessFactor": 2.5}))).materials[0]
    assert m.roughness_factor == 0.0


def test_an_extension_texture_keeps_its_uv_set_when_the_export_renumbers_them(tmp_path, run):
    """Occlusion reads TEXCOORD_1 and a clearcoat texture TEXCOORD_0: the export numbers the sets
    its core slots read first, and the clearcoat texture's texCoord follows its set."""
    uv0 = np.array([[0, 1], [1, 1], [0, 0]], np.float32)
    uv1 = np.array([[0.1, 0.2], [0.3, 0.2], [0.1, 0.1]], np.float32)
    blob = TRI.tobytes() + uv0.tobytes() + uv1.tobytes()
    png = tmp_path / "t.png"
    write_image(png, np.random.default_rng(1).random((4, 4, 3), dtype=np.float32))
    doc = _doc(
        buffers=[{"byteLength": len(blob),
                  "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        bufferViews=[{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24},
                     {"buffer": 0, "byteOffset": 60, "byteLength": 24}],
        images=[{"uri": "t.png"}], textures=[{"source": 0}],
        materials=[{"occlusionTexture": {"index": 0, "texCoord": 1},
                    "extensions": {"KHR_materials_clearcoat": {
                        "clearcoatFactor": 1, "clearcoatTexture": {"index": 0, "texCoord": 0}}}}],
        extensionsUsed=["KHR_materials_clearcoat"],
    )  # fmt: skip
    doc["accessors"] += [
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
        {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
    ]
    attrs = {"POSITION": 0, "TEXCOORD_0": 1, "TEXCOORD_1": 2}
    doc["meshes"] = [{"primitives": [{"attributes": attrs, "material": 0}]}] * 2
    del doc["scenes"], doc["scene"]
    src = _write(tmp_path / "c.gltf", doc)
    out = tmp_path / "o" / "c.gltf"
    out.parent.mkdir()
    assert run("export", src, "-o", out).code == 0
    got = json.loads(out.read_text())
    bin_ = (out.parent / got["buffers"][0]["uri"]).read_bytes()
    coord = got["materials"][0]["extensions"]["KHR_materials_clearcoat"]["clearcoatTexture"]
    acc = got["accessors"][
        got["meshes"][0]["primitives"][0]["attributes"][f"TEXCOORD_{coord.get('texCoord', 0)}"]
    ]
    view = got["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    uv = np.frombuffer(bin_[start : start + 24], np.float32).reshape(3, 2)
    np.testing.assert_allclose(sorted(map(tuple, uv)), sorted(map(tuple, uv0)))


def _webp_doc(tmp_path, fallback: bool, embedded: bool = False) -> dict:
    """A textured triangle whose texture is EXT_texture_webp's image (and a PNG ``source`` as the
    fallback when ``fallback``)."""
    px = np.zeros((16, 16, 4), np.float32)  # top half red, bottom half blue (WebP is lossy)
    px[:8, :, 0], px[8:, :, 2], px[..., 3] = 1.0, 1.0, 1.0
    write_image(tmp_path / "t.webp", px)
    write_image(tmp_path / "fallback.png", np.full((4, 4, 4), 0.5, np.float32))
    uv = np.array([[0, 0], [1, 0], [0, 1]], np.float32).tobytes()
    data = TRI.tobytes() + uv
    doc = _doc(scenes=[{"nodes": [0]}], nodes=[{"mesh": 0}])
    doc["buffers"] = [{"byteLength": len(data),
                       "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}]  # fmt: skip
    doc["bufferViews"] = [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}]  # fmt: skip
    doc["accessors"].append({"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"})
    doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}]  # fmt: skip
    doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    webp = {"uri": "t.webp"}
    if embedded:
        webp = {"uri": "data:image/webp;base64," + base64.b64encode((tmp_path / "t.webp").read_bytes()).decode()}  # fmt: skip
    doc["images"] = [webp, {"uri": "fallback.png"}]
    tex = {"extensions": {"EXT_texture_webp": {"source": 0}}}
    if fallback:
        tex["source"] = 1
    doc["textures"] = [tex]
    doc["extensionsUsed"] = ["EXT_texture_webp"]
    if not fallback:
        doc["extensionsRequired"] = ["EXT_texture_webp"]
    return doc


def test_a_webp_texture_is_read_as_png(tmp_path, run):
    """EXT_texture_webp (glTF-Transform's ``webp``, many web pipelines): the file was refused
    ("requires extension EXT_texture_webp"); its image is now decoded to the PNG USD reads."""
    from suture.pipeline.core.images import read_texture

    for embedded in (False, True):
        a = ingest.load(_write(tmp_path / "w.gltf", _webp_doc(tmp_path, False, embedded)))
        tex = a.textures[a.materials[0].base_color.texture]
        assert tex.name == ("t.png" if not embedded else "image_0.png")
        assert tex.data.startswith(b"\x89PNG")
        px = read_texture(tex, keep_8bit=True).astype(int)
        assert px.shape == (16, 16, 4)
        assert np.abs(px[2, 8] - [255, 0, 0, 255]).max() < 24
        assert np.abs(px[13, 8] - [0, 0, 255, 255]).max() < 24
    out = tmp_path / "out"
    assert run("ingest", tmp_path / "w.gltf", "-o", out).code == 0
    assert (out / "textures" / "image_0.png").read_bytes().startswith(b"\x89PNG")
    r = run("export", out, "-o", tmp_path / "back.glb")
    assert r.code == 0, r.err
    back = ingest.load(tmp_path / "back.glb")
    (tex,) = back.textures
    assert tex.data.startswith(b"\x89PNG")
    assert (
        np.abs(read_texture(tex, keep_8bit=True).astype(int)[13, 8] - [0, 0, 255, 255]).max() < 24
    )


def test_a_webp_texture_with_a_fallback_reads_the_fallback(tmp_path):
    a = ingest.load(_write(tmp_path / "w.gltf", _webp_doc(tmp_path, True)))
    assert a.textures[a.materials[0].base_color.texture].name == "fallback.png"


def test_a_malformed_webp_source_is_a_one_line_error(tmp_path, run):
    """An array or object as EXT_texture_webp's source ended in exit 4 (TypeError), true read
    as image 1."""
    for bad in ([0], {}, True):
        doc = _webp_doc(tmp_path, False)
        doc["textures"][0]["extensions"]["EXT_texture_webp"]["source"] = bad
        r = run("inspect", _write(tmp_path / "w.gltf", doc))
        assert r.code == 3, r.err
        assert "EXT_texture_webp.source must be a non-negative integer" in r.err
