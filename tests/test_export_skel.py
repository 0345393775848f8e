"""Skins, animations and morph targets through glTF -> USD -> glTF and USD -> glTF -> USD.

Positions are compared where they are evaluated independently: three.js (GLTFLoader and
AnimationMixer) on the source and on suture's glTF, UsdSkel's own skinning (BakeSkinning) on
suture's USD; all within 1e-5 of the bounding-box diagonal, at several times of every clip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdSkel
from suture.pipeline import ingest
from suture.pipeline.export import WriteOptions
from suture.pipeline.export.stage import ExportOptions, export_file
from suture.pipeline.ingest.stage import IngestOptions, ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import (
    GltfBuilder,
    diagonal,
    khronos,
    set_distance,
    three_available,
    three_points,
    usd_points,
    variant_names,
)

TOL = 1e-5
CORPUS_CASES = {
    "simple_skin": "assimp/test/models/glTF2/simple_skin/simple_skin.gltf",
    "CesiumMan": "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb",
    "AnimatedMorphCube": "assimp/test/models/glTF2/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf",
    "AnimatedMorphSphere": "assimp/test/models/glTF2/AnimatedMorphSphere/glTF/AnimatedMorphSphere.gltf",
    "SimpleMorph": "assimp/test/models/glTF2/SimpleMorph/glTF/SimpleMorph.gltf",
    "MorphPrimitivesTest": "assimp/test/models/glTF2/MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf",
}

needs_three = pytest.mark.skipif(
    not three_available(), reason="three (npm) is not installed; ci/setup installs it"
)


def _times(duration: float) -> list[float]:
    return [0.0, *map(float, np.linspace(0.0, duration, 6)[1:-1])]


def _roundtrip(src: Path, tmp: Path) -> tuple[Path, Path]:
    asset = tmp / "asset"
    ingest_file(src, asset, IngestOptions(force=True))
    out = tmp / "out.glb"
    export_file(asset, out, ExportOptions(write=WriteOptions(force=True)))
    return asset / "asset.usda", out


def _counts(path: Path) -> dict:
    a = ingest.load(path)
    return {
        "joints": [len(s.joints) for s in a.skins],
        "clips": len(a.animations),
        "channels": [len(c.channels) for c in a.animations],
        "keys": [sum(len(ch.times) for ch in c.channels) for c in a.animations],
        "targets": sorted(len(m.morph_targets) for m in a.meshes),
        "weighted": sorted(m.skin.indices.shape[1] for m in a.meshes if m.skin is not None),
    }


def _check_positions(src: Path, usd: Path, out: Path, times: list[float] | None = None) -> int:
    """Source (three.js) against USD (UsdSkel) and suture's glTF (three.js); the clips compared."""
    clips, _ = three_points(src, -1, [])
    names = variant_names(usd)
    asked = times
    for c, clip in enumerate(clips or [None]):
        if not clip:
            times = [0.0]
        else:  # inside the clip (past its end three.js and USD need not agree)
            times = (
                [t for t in asked if t <= clip["duration"]] if asked else _times(clip["duration"])
            )
        _, ref = three_points(src, c if clip else -1, times)
        got_usd = usd_points(usd, names[c] if names else None, times)
        _, got_gltf = three_points(out, c if clip else -1, times)
        for t, r, u, g in zip(times, ref, got_usd, got_gltf, strict=True):
            scale = diagonal(r)
            assert set_distance(r, u) <= TOL * scale, (src.name, c, t, "usd")
            assert set_distance(r, g) <= TOL * scale, (src.name, c, t, "gltf")
    return len(clips)


@needs_three
@pytest.mark.parametrize("name", sorted(CORPUS_CASES))
def test_corpus_gltf_usd_gltf(name, corpus, tmp_path):
    src = corpus / CORPUS_CASES[name]
    usd, out = _roundtrip(src, tmp_path)
    assert validate_asset(usd.parent).ok
    assert _counts(out) == _counts(src)
    before, after = khronos(src), khronos(out)
    assert after["errors"] == 0, after
    assert after["codes"] <= before["codes"], after["codes"] - before["codes"]
    clips = _check_positions(src, usd, out)
    assert clips == len(ingest.load(src).animations)


@needs_three
@pytest.mark.parametrize("name", sorted(CORPUS_CASES))
def test_corpus_usd_gltf_usd(name, corpus, tmp_path):
    """suture's USD written out as glTF and read back: UsdSkel evaluates both the same."""
    usd, out = _roundtrip(corpus / CORPUS_CASES[name], tmp_path / "a")
    again = tmp_path / "b"
    ingest_file(out, again)
    assert validate_asset(again).ok
    first = ingest.load(usd)
    end = first.animations[0].time_range()[1] if first.animations else 0.0
    times = [0.0, *(t * end for t in (0.3, 0.55, 0.8))] if end else [0.0]
    for a, b in zip(
        usd_points(usd, None, times), usd_points(again / "asset.usda", None, times), strict=True
    ):
        assert set_distance(a, b) <= TOL * diagonal(a)
    assert _counts(again / "asset.usda") == _counts(usd)


def _generated(path: Path) -> Path:
    """A three-joint skinned bar with a morph target and a rigid animated prop; two clips:
    "wave" (LINEAR rotations, STEP translations, STEP weights) and "spline" (CUBICSPLINE)."""
    g = GltfBuilder()
    rows = 7
    y = np.repeat(np.linspace(0.0, 3.0, rows), 4)
    ring = np.tile([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]], (rows, 1))
    pos = np.column_stack([ring[:, 0], y, ring[:, 1]])
    tris = []
    for r in range(rows - 1):
        for k in range(4):
            a, b = 4 * r + k, 4 * r + (k + 1) % 4
            tris += [[a, b, b + 4], [a, b + 4, a + 4]]
    joint = np.minimum((y // 1.0).astype(int), 2)
    frac = y - joint
    joints = np.column_stack(
        [joint, np.minimum(joint + 1, 2), np.zeros_like(joint), np.zeros_like(joint)]
    )
    w1 = np.where(joint < 2, frac * 0.5, 0.0)
    weights = np.column_stack([1 - w1, w1, np.zeros_like(w1), np.zeros_like(w1)])
    bulge = np.zeros_like(pos)
    bulge[:, [0, 2]] = pos[:, [0, 2]] * np.sin(y / 3.0 * np.pi)[:, None]
    attrs = {
        "POSITION": g.accessor(pos, minmax=True),
        "JOINTS_0": g.accessor(joints, 5121),
        "WEIGHTS_0": g.accessor(weights),
    }
    target = {"POSITION": g.accessor(bulge, minmax=True)}
    g.add(
        "meshes",
        {
            "name": "bar",
            "primitives": [
                {
                    "attributes": attrs,
                    "indices": g.accessor(np.array(tris).reshape(-1), 5123),
                    "targets": [target],
                }
            ],
            "weights": [0.25],
        },
    )
    box = pos[:8] * [1, 1, 1] + [0, 0, 0]
    g.add(
        "meshes",
        {
            "name": "prop",
            "primitives": [
                {
                    "attributes": {"POSITION": g.accessor(box, minmax=True)},
                    "indices": g.accessor(np.array(tris[:8]).reshape(-1), 5123),
                }
            ],
        },
    )
    # nodes: 0 root, 1 bar (skinned), 2..4 joints, 5 prop
    g.add("nodes", {"name": "root", "children": [1, 2, 5]})
    g.add("nodes", {"name": "bar", "mesh": 0, "skin": 0})
    g.add("nodes", {"name": "j0", "children": [3]})
    g.add("nodes", {"name": "j1", "translation": [0, 1, 0], "children": [4]})
    g.add("nodes", {"name": "j2", "translation": [0, 1, 0]})
    g.add("nodes", {"name": "prop", "mesh": 1, "translation": [2, 0, 0]})
    g.doc["scenes"][0]["nodes"] = [0]
    ibm = np.stack([np.eye(4)] * 3)
    for j in range(3):
        ibm[j, 3, 1] = -j  # row-vector layout == glTF's column-major
    g.add(
        "skins",
        {"joints": [2, 3, 4], "inverseBindMatrices": g.accessor(ibm.reshape(3, 16), kind="MAT4")},
    )

    def quat_z(a):
        return np.column_stack([np.zeros_like(a), np.zeros_like(a), np.sin(a / 2), np.cos(a / 2)])

    def sampler(anim, times, values, interp, node, path):
        s = len(anim["samplers"])
        anim["samplers"].append(
            {
                "input": g.accessor(times, minmax=True),
                "output": g.accessor(values),
                "interpolation": interp,
            }
        )
        anim["channels"].append({"sampler": s, "target": {"node": node, "path": path}})

    wave = {"name": "wave", "samplers": [], "channels": []}
    t = np.array([0.0, 0.5, 1.0, 1.5])
    sampler(wave, t, quat_z(np.array([0.0, 0.6, -0.4, 0.0])), "LINEAR", 3, "rotation")
    sampler(
        wave,
        t,
        np.array([[0, 0, 0], [0.3, 0, 0], [0.3, 0.2, 0], [0, 0, 0]]),
        "STEP",
        2,
        "translation",
    )
    sampler(wave, np.array([0.0, 0.7, 1.2]), np.array([0.0, 1.0, 0.5]), "STEP", 1, "weights")
    sampler(wave, t, quat_z(np.array([0.0, 1.2, 2.4, 3.6])), "LINEAR", 5, "rotation")
    spline = {"name": "spline", "samplers": [], "channels": []}
    ts = np.array([0.0, 0.4, 1.0])
    tangents = quat_z(np.array([0.0, 0.5, 0.0])) * [1, 1, 1, 0]
    keys = quat_z(np.array([0.0, 0.8, 0.2]))
    sampler(
        spline,
        ts,
        np.stack([tangents, keys, tangents], 1).reshape(-1, 4),
        "CUBICSPLINE",
        4,
        "rotation",
    )
    tv = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0, 0]], dtype=float)
    vals = np.array([[0, 0, 0], [0, 0.4, 0.1], [0, 0, 0]], dtype=float) + [2, 0, 0]
    sampler(spline, ts, np.stack([tv, vals, tv], 1).reshape(-1, 3), "CUBICSPLINE", 5, "translation")
    g.doc["animations"] = [wave, spline]
    return g.save(path)


@needs_three
def test_generated_two_clips_step_and_cubicspline(tmp_path):
    src = _generated(tmp_path / "gen.gltf")
    assert khronos(src)["errors"] == 0
    usd, out = _roundtrip(src, tmp_path)
    assert validate_asset(usd.parent).ok
    stage = Usd.Stage.Open(str(usd))
    vset = stage.GetDefaultPrim().GetVariantSet("animation")
    assert vset.GetVariantNames() == ["spline", "wave"] and vset.GetVariantSelection() == "wave"
    assert stage.GetTimeCodesPerSecond() == 30 and stage.GetEndTimeCode() == pytest.approx(45)
    assert any(p.IsA(UsdSkel.Animation) for p in stage.Traverse())
    # on the 30 fps grid, where the sampled CUBICSPLINE keys are exact, and not on a STEP key
    # whose float32 time is not a whole time code (USD ramps over the STEP_EPSILON before it)
    assert _check_positions(src, usd, out, [0.0, 0.3, 0.5, 0.6, 0.9, 1.0, 1.3]) == 2
    before, after = _counts(src), _counts(out)
    # CUBICSPLINE keys come back as the 30 fps samples they were written as; the rest as authored
    assert before["clips"] == after["clips"] == 2 and before["channels"] == after["channels"]
    assert after["keys"][0] == before["keys"][0] and after["keys"][1] == 2 * 31
    assert khronos(out)["errors"] == 0
    a = ingest.load(out)
    interp = {(c.node, c.path): c.interpolation for c in a.animations[0].channels}
    assert sorted(interp.values()) == ["LINEAR", "LINEAR", "STEP", "STEP"]


def test_step_keys_hold_in_usd(tmp_path):
    src = _generated(tmp_path / "gen.gltf")
    usd, _ = _roundtrip(src, tmp_path)
    stage = Usd.Stage.Open(str(usd))
    anim = next(UsdSkel.Animation(p) for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    tr = anim.GetTranslationsAttr()
    # the root joint's STEP translation: held until just before the next key, then the new value
    assert tr.Get(0.5 * 30 - 0.01)[0][0] == pytest.approx(0.0)
    assert tr.Get(0.5 * 30)[0][0] == pytest.approx(0.3)
    assert tr.Get(0.9 * 30)[0][0] == pytest.approx(0.3)


def test_foreign_usdskel_is_read_with_its_animation(tmp_path):
    """A UsdSkel file suture did not write (no suture customData): skeleton, skin and clip."""
    usda = tmp_path / "skin.usda"
    usda.write_text(
        """#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = 1
    timeCodesPerSecond = 24
    startTimeCode = 1
    endTimeCode = 25
)
def SkelRoot "Root"
{
    def Skeleton "Skel" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token[] joints = ["Hip", "Hip/Knee"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        rel skel:animationSource = </Root/Skel/Anim>
        def SkelAnimation "Anim"
        {
            uniform token[] joints = ["Hip/Knee"]
            quatf[] rotations.timeSamples = { 1: [(1,0,0,0)], 25: [(0.7071068,0,0,0.7071068)] }
            float3[] translations = [(0,1,0)]
            half3[] scales = [(1,1,1)]
        }
    }
    def Mesh "Leg" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0,0,0), (0.2,0,0), (0.2,2,0), (0,2,0)]
        int[] primvars:skel:jointIndices = [0, 0, 1, 1] (
            interpolation = "vertex"
            elementSize = 1
        )
        float[] primvars:skel:jointWeights = [1, 1, 1, 1] (
            interpolation = "vertex"
            elementSize = 1
        )
        rel skel:skeleton = </Root/Skel>
    }
}
"""
    )
    a = ingest.load(usda)
    assert a.warnings == []
    assert len(a.skins) == 1 and len(a.skins[0].joints) == 2
    assert a.meshes[0].skin.indices.shape == (4, 4)
    assert [c.path for c in a.animations[0].channels] == ["rotation"]
    assert a.animations[0].time_range() == pytest.approx((1 / 24, 25 / 24))
    out = tmp_path / "leg.glb"
    export_file(usda, out)
    if three_available():
        times = [1 / 24, 13 / 24, 25 / 24]
        _, got = three_points(out, 0, times)
        for t, u, g in zip(times, usd_points(usda, None, times), got, strict=True):
            assert set_distance(u, g) <= TOL * diagonal(u), t


def test_ingest_fps_flag_sets_the_time_codes(tmp_path, run):
    src = _generated(tmp_path / "gen.gltf")
    assert run("ingest", src, "-o", tmp_path / "a", "--fps", "24").code == 0
    stage = Usd.Stage.Open(str(tmp_path / "a" / "asset.usda"))
    assert stage.GetTimeCodesPerSecond() == 24
    end = max(a.time_range()[1] for a in ingest.load(src).animations)
    assert stage.GetEndTimeCode() == pytest.approx(end * 24)
    r = run("ingest", src, "-o", tmp_path / "b", "--fps", "0")
    assert r.code == 2 and "--fps" in r.err


def test_usd_blend_shape_inbetweens_are_kept(tmp_path):
    """A UsdSkel blend shape with an inbetween (at weight 0.5) goes through suture's USD: UsdSkel
    evaluates the source and the asset the same at weights between and past the inbetween; a glTF
    export, which cannot hold it, says so."""
    usda = tmp_path / "face.usda"
    usda.write_text(
        """#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = 1
    timeCodesPerSecond = 24
    startTimeCode = 0
    endTimeCode = 24
)
def SkelRoot "Root"
{
    def Skeleton "Skel" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token[] joints = ["Head"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
        rel skel:animationSource = </Root/Skel/Anim>
        def SkelAnimation "Anim"
        {
            uniform token[] blendShapes = ["smile"]
            float[] blendShapeWeights.timeSamples = { 0: [0], 24: [1] }
        }
    }
    def Mesh "Face" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
        uniform token[] skel:blendShapes = ["smile"]
        rel skel:blendShapeTargets = </Root/Face/Smile>
        rel skel:skeleton = </Root/Skel>
        def BlendShape "Smile" (
            prepend apiSchemas = ["BlendShapeInbetween"]
        )
        {
            uniform vector3f[] offsets = [(0, 0, 1), (0, 0, 1)]
            uniform int[] pointIndices = [2, 3]
            uniform vector3f[] inbetweens:half = [(0.5, 0, 0), (-0.5, 0, 0)] (
                weight = 0.5
            )
        }
    }
}
"""
    )
    a = ingest.load(usda)
    (t,) = a.meshes[0].morph_targets
    assert [w for w, _ in t.inbetweens] == [0.5]
    assert not any("inbetween" in w for w in a.warnings)
    asset = tmp_path / "asset"
    ingest_file(usda, asset)
    assert validate_asset(asset).ok
    times = [0.0, 0.25, 0.5, 0.75, 1.0]  # seconds: weights 0 .. 1 through the inbetween
    src, got = usd_points(usda, None, times), usd_points(asset / "asset.usda", None, times)
    for tm, s, g in zip(times, src, got, strict=True):
        assert set_distance(s, g) <= TOL * diagonal(s), tm
    # the inbetween bends the path: at weight 0.5 the top points sit at its offsets (x +- 0.5),
    # not halfway to the full shape's (z 0.5)
    assert set_distance(src[2][2:], np.array([[1.5, 1, 0], [-0.5, 1, 0]])) < 1e-6
    r = export_file(asset, tmp_path / "face.glb")
    assert any("1 blend-shape inbetween(s) not carried (glTF has none)" in w for w in r.warnings)
