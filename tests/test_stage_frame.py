"""A USD stage in centimetres with Z up (Maya's and 3ds Max's defaults, Blender's Z up) exports to
glTF, which is +Y up in metres, upright and to scale: one root node turns and scales the scene, and
lights' ranges are given in metres (their properties ignore node scale; a camera's view space is
its node's, so its clipping range stays in the stage's units). OBJ gets the same frame. The
renderer's named views and default light stand up in the stage's up axis. Before, such an asset came out of export
100x too large and lying on its back, and rendered lying down."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom
from suture.pipeline import ingest
from suture.pipeline.core.transforms import from_y_up, y_up_meters

QUADS = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (1, 5, 7, 3), (0, 2, 6, 4)]


def post(path: Path, up: str, mpu: float | None = 0.01, camera: bool = False) -> Path:
    """A 20 x 20 x 200 box standing on the ground along the stage's up axis (``mpu`` None: no
    metersPerUnit authored)."""
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, up)
    if mpu is not None:
        UsdGeom.SetStageMetersPerUnit(st, mpu)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/tall").GetPrim())
    m = UsdGeom.Mesh.Define(st, "/tall/post")
    m.CreateSubdivisionSchemeAttr("none")
    k = 2 if up == "Z" else 1  # the up axis

    def p(x, depth, height):
        v = [x, 0.0, 0.0]
        v[k], v[3 - k] = height, depth
        return Gf.Vec3f(*v)

    m.CreatePointsAttr([p(x, a, b) for b in (0, 200) for a in (0, 20) for x in (0, 20)])
    m.CreateFaceVertexCountsAttr([4] * 6)
    m.CreateFaceVertexIndicesAttr([i for q in QUADS for i in q])
    if camera:
        cam = UsdGeom.Camera.Define(st, "/tall/cam")
        cam.CreateClippingRangeAttr(Gf.Vec2f(1, 5000))
    st.Save()
    return path


def _world_bounds(asset) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([
        (np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node))[:, :3]
        for m in asset.meshes
    ])  # fmt: skip
    return pts.min(axis=0), pts.max(axis=0)


def _glb_json(path: Path) -> dict:
    data = path.read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    return json.loads(data[20 : 20 + n])


def test_frame_matrix():
    assert y_up_meters("Y", 1.0) is None
    z = y_up_meters("Z", 0.01)
    assert np.allclose(np.array([0, 0, 100, 1]) @ z, [0, 1, 0, 1])  # 100 cm up is 1 m up
    assert np.allclose(np.array([0, 100, 0, 1]) @ z, [0, 0, -1, 1])  # +Y (away) is -Z
    assert np.allclose(from_y_up((0, 1, 0), "Z"), [0, 0, 1])
    assert np.allclose(from_y_up((0, 0, 1), "Z"), [0, -1, 0])  # the front view looks from -Y
    assert np.allclose(from_y_up((0.3, 1, 2), "Y"), [0.3, 1, 2])


@pytest.mark.parametrize("up", ["Z", "Y"])
def test_gltf_export_is_upright_in_metres(tmp_path, run, up):
    out = tmp_path / "post.glb"
    assert run("export", post(tmp_path / "post.usda", up, camera=True), "-o", out).code == 0
    lo, hi = _world_bounds(ingest.load(out))
    assert np.allclose(hi - lo, [0.2, 2.0, 0.2], atol=1e-6)  # 2 m tall along +Y
    assert np.allclose(lo[1], 0.0, atol=1e-6)
    doc = _glb_json(out)
    (root,) = doc["scenes"][0]["nodes"]
    assert doc["nodes"][root]["name"] == "tall" and doc["nodes"][root]["scale"] == [0.01] * 3
    assert ("rotation" in doc["nodes"][root]) == (up == "Z")
    # the camera's view space is its node's, in centimetres under the root's scale
    assert doc["cameras"][0]["perspective"]["znear"] == pytest.approx(1.0)
    assert doc["cameras"][0]["perspective"]["zfar"] == pytest.approx(5000.0)


def test_a_y_up_metre_asset_has_no_extra_root(tmp_path, run, fixtures):
    out = tmp_path / "t.glb"
    assert run("convert", fixtures / "torus.glb", out).code == 0
    doc = _glb_json(out)
    assert all("scale" not in doc["nodes"][n] for n in doc["scenes"][0]["nodes"])
    assert len(doc["nodes"]) == len(ingest.load(fixtures / "torus.glb").nodes)


def test_obj_export_is_upright_in_metres(tmp_path, run):
    out = tmp_path / "post.obj"
    assert run("export", post(tmp_path / "post.usda", "Z"), "-o", out).code == 0
    v = np.array(
        [ln.split()[1:] for ln in out.read_text().splitlines() if ln.startswith("v ")], float
    )
    assert np.allclose(v.max(axis=0) - v.min(axis=0), [0.2, 2.0, 0.2])


def test_named_views_stand_up_in_the_stage_up_axis(tmp_path, run):
    from suture.pipeline.render.stage import RenderOptions
    from suture.pipeline.render.stage import run as render

    images = {}
    for up in ("Z", "Y"):
        assert run("ingest", post(tmp_path / f"{up}.usda", up), "-o", tmp_path / up).code == 0
        opts = RenderOptions(width=64, height=64, view="front", shadow_samples=0, ao_samples=0)
        images[up] = render(tmp_path / up, opts).image[..., :3]
    for up, im in images.items():
        fg = np.abs(im - im[0, 0]).max(axis=2) > 0.01
        ys, xs = np.nonzero(fg)
        assert np.ptp(ys) > 4 * np.ptp(xs), up  # the post stands: tall and narrow
    assert np.abs(images["Z"] - images["Y"]).max() < 1e-3


def test_unauthored_meters_per_unit_is_usds_fallback_and_said(tmp_path, run):
    """USD reads a stage without ``metersPerUnit`` as centimetres; the export follows it and says so."""
    path = post(tmp_path / "post.usda", "Y", mpu=None)
    assert "metersPerUnit" not in path.read_text()
    a = ingest.load(path)
    assert a.meters_per_unit == 0.01
    assert a.warnings == [
        "metersPerUnit is not authored: read as USD's fallback, 0.01 (centimetres)"
    ]
    out = tmp_path / "post.glb"
    r = run("export", path, "-o", out)
    assert r.code == 0 and "metersPerUnit is not authored" in r.err
    lo, hi = _world_bounds(ingest.load(out))
    assert np.allclose(hi - lo, [0.2, 2.0, 0.2], atol=1e-6)
