"""Buffer data URIs of any media type read as their data: the native loader (tinygltf) reads only
``application/octet-stream`` and ``application/gltf-buffer`` base64 URIs as data and took any
other for a file name ("File not found : data:application/foo;base64,..."), or ended in an
internal error when the name it decoded was not UTF-8. Ingest decodes them and hands the native
loader its own form; a native error quoting bytes that are not UTF-8 reads with '?' for them."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from suture import _native
from suture.pipeline import ingest

POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)


def _doc(uri: str) -> dict:
    return {
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": 36, "uri": uri}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]}
        ],
    }  # fmt: skip


B64 = base64.b64encode(POINTS.tobytes()).decode()
PERCENT = "".join(f"%{b:02X}" for b in POINTS.tobytes())


@pytest.mark.parametrize(
    "uri",
    [
        "data:application/octet-stream;base64," + B64,  # the native loader's own
        "data:application/foo;base64," + B64,
        "data:application/gltf%buffer;base64," + B64,  # decoded by tinygltf as a name not UTF-8
        "data:APPLICATION/OCTET-STREAM;base64," + B64,
        "data:;base64," + B64,
        "data:application/octet-stream," + PERCENT,  # not base64: percent-encoded bytes
    ],
)
def test_a_buffer_data_uri_reads_as_its_data(tmp_path, uri):
    p = tmp_path / "t.gltf"
    p.write_text(json.dumps(_doc(uri)))
    (m,) = ingest.load(p).meshes
    np.testing.assert_array_equal(m.points, POINTS)


def test_a_glb_with_a_second_buffer_as_a_foreign_data_uri(tmp_path):
    """Its BIN chunk (buffer 0) comes along when the document is handed over as text."""
    doc = _doc("data:application/foo;base64," + B64)
    doc["buffers"].insert(0, {"byteLength": 36})
    doc["bufferViews"] = [{"buffer": 0, "byteLength": 36}, {"buffer": 1, "byteLength": 36}]
    doc["accessors"].append(dict(doc["accessors"][0], bufferView=1))
    doc["meshes"][0]["primitives"].append({"attributes": {"POSITION": 1}})
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    body += struct.pack("<II", 36, 0x004E4942) + (POINTS + 2).tobytes()
    p = tmp_path / "t.glb"
    p.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    points = sorted(m.points.tolist() for m in ingest.load(p).meshes)
    assert points == sorted([(POINTS + 2).tolist(), POINTS.tolist()])


def test_a_native_error_quoting_bytes_that_are_not_utf8_reads(tmp_path):
    doc = json.dumps(
        {"asset": {"version": "2.0"}, "buffers": [{"uri": "x%b0y.bin", "byteLength": 4}]}
    )
    with pytest.raises(_native.FormatError) as e:
        _native.load_gltf_text(doc, str(tmp_path), False)
    assert str(e.value) == "File not found : x?y.bin"
