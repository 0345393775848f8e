"""Independent evaluations of animated assets for the fidelity tests: three.js (GLTFLoader and
AnimationMixer, in node) for glTF files, UsdSkel's own skinning (``UsdSkel.BakeSkinning`` on a
flattened copy) for USD; both give the world-space points of every mesh at given times."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
MODULES = Path(os.environ.get("SUTURE_NODE_MODULES", str(ROOT / "ci" / "node" / "node_modules")))


def three_available() -> bool:
    return bool(shutil.which("node")) and (MODULES / "three").is_dir()


def node_json(script: str, *args: str):
    """The JSON that ``node ci/SCRIPT ARGS`` prints (with suture's npm modules)."""
    p = subprocess.run(
        ["node", str(ROOT / "ci" / script), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "SUTURE_NODE_MODULES": str(MODULES)},
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def three_points(path: Path, clip: int, times: list[float]) -> tuple[list[dict], list[np.ndarray]]:
    """(the clips three.js sees, world points at each time in seconds) of a glTF file."""
    out = node_json("gltf_eval.mjs", str(path), str(clip), *(repr(float(t)) for t in times))
    return out["clips"], [np.asarray(s, dtype=np.float64).reshape(-1, 3) for s in out["samples"]]


def three_strokes(path: Path) -> list[tuple[str, np.ndarray]]:
    """(three.js object type, world points in drawing order) of a glTF file's points and lines."""
    out = node_json("gltf_eval.mjs", str(path), "-1")["strokes"]
    return [(s["kind"], np.asarray(s["points"], dtype=np.float64).reshape(-1, 3)) for s in out]


def usd_strokes(path: Path) -> list[tuple[str, np.ndarray]]:
    """The same of a USD file, read by UsdGeom: Points, and linear BasisCurves as the three.js
    object that draws them (one two-point curve per segment: LineSegments; one periodic curve:
    LineLoop; one open curve: Line)."""
    stage = Usd.Stage.Open(str(path))
    out = []
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()):
        if not (prim.IsA(UsdGeom.Points) or prim.IsA(UsdGeom.BasisCurves)):
            continue
        p = np.asarray(UsdGeom.PointBased(prim).GetPointsAttr().Get(), dtype=np.float64)
        m = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0.0))
        p = p @ m[:3, :3] + m[3, :3]
        if prim.IsA(UsdGeom.Points):
            out.append(("Points", p))
            continue
        c = UsdGeom.BasisCurves(prim)
        counts = list(c.GetCurveVertexCountsAttr().Get())
        periodic = c.GetWrapAttr().Get() == UsdGeom.Tokens.periodic
        assert c.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        if len(counts) == 1:
            out.append(("LineLoop" if periodic else "Line", p))
        else:
            assert set(counts) == {2} and not periodic, counts
            out.append(("LineSegments", p))
    return out


def segments(kind: str, p: np.ndarray) -> set[tuple]:
    """What a point or line object draws, order free: its points, or its segments as unordered
    pairs of points (rounded to 1e-6)."""
    q = [tuple(np.round(x, 6)) for x in p]
    if kind == "Points":
        return set(q)
    if kind == "LineSegments":
        pairs = [(q[i], q[i + 1]) for i in range(0, len(q) - 1, 2)]
    else:
        ring = q + ([q[0]] if kind == "LineLoop" else [])
        pairs = list(zip(ring[:-1], ring[1:], strict=True))
    return {tuple(sorted(s)) for s in pairs}


def usd_points(path: Path, variant: str | None, times: list[float]) -> list[np.ndarray]:
    """World points of every mesh of a USD file at each time (seconds), skinned by UsdSkel."""
    stage = Usd.Stage.Open(str(path))
    if variant is not None:
        stage.SetEditTarget(stage.GetSessionLayer())
        stage.GetDefaultPrim().GetVariantSet("animation").SetVariantSelection(variant)
    flat = Usd.Stage.Open(stage.Flatten())
    codes = [t * flat.GetTimeCodesPerSecond() for t in times]
    # BakeSkinning computes at the animations' own samples: give them one at each time asked,
    # holding USD's own interpolated value there
    for prim in flat.Traverse():
        if prim.IsA(UsdSkel.Animation):
            for attr in prim.GetAttributes():
                if attr.GetNumTimeSamples():
                    values = [attr.Get(tc) for tc in codes]
                    for tc, v in zip(codes, values, strict=True):
                        attr.Set(v, tc)
    if codes:
        assert UsdSkel.BakeSkinning(flat.Traverse(), Gf.Interval(min(codes), max(codes)))
    return [_world_points(flat, tc) for tc in codes]


def _world_points(stage: Usd.Stage, tc: float) -> np.ndarray:
    """Every mesh's points in world space: instances and point-instancer copies each drawn."""
    pts = []
    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()))
    for prim in it:
        if prim.IsA(UsdGeom.PointInstancer):
            it.PruneChildren()
            pi = UsdGeom.PointInstancer(prim)
            rows = pi.ComputeInstanceTransformsAtTime(tc, tc)
            idx = pi.GetProtoIndicesAttr().Get(tc)
            world = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            for k, proto in enumerate(pi.GetPrototypesRel().GetTargets()):
                base = np.asarray(
                    UsdGeom.Xformable(stage.GetPrimAtPath(proto)).ComputeLocalToWorldTransform(tc)
                )
                for mp in Usd.PrimRange(stage.GetPrimAtPath(proto)):
                    if not mp.IsA(UsdGeom.Mesh):
                        continue
                    local = np.asarray(
                        UsdGeom.Xformable(mp).ComputeLocalToWorldTransform(tc)
                    ) @ np.linalg.inv(base)
                    p = np.asarray(UsdGeom.Mesh(mp).GetPointsAttr().Get(tc), dtype=np.float64)
                    for j, r in enumerate(rows):
                        if idx[j] == k:
                            m = local @ np.asarray(r) @ world
                            pts.append(p @ m[:3, :3] + m[3, :3])
        elif prim.IsA(UsdGeom.Mesh):
            p = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(tc), dtype=np.float64)
            m = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc))
            pts.append(p @ m[:3, :3] + m[3, :3])
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance between two point sets (vertex order and welding free)."""
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else float("inf")
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


def diagonal(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(0) - points.min(0)))


def variant_names(path: Path) -> list[str]:
    """The ``animation`` variants of a USD file in clip order."""
    from suture.pipeline.core.usd_skel_read import clip_variants

    return clip_variants(Usd.Stage.Open(str(path)))


__all__ = [
    "diagonal",
    "segments",
    "three_strokes",
    "usd_strokes",
    "set_distance",
    "three_available",
    "three_points",
    "usd_points",
    "variant_names",
]


def khronos(path: Path) -> dict:
    """The Khronos validator's report of one file: errors, warnings and the codes of both."""
    from tests.conftest import node_validator

    cmd = node_validator()
    if cmd is None:
        if os.environ.get("CI"):
            raise AssertionError("gltf-validator (npm) is missing in CI; ci/setup installs it")
        import pytest

        pytest.skip("gltf-validator (npm) is not installed; ci/setup installs it")
    r = subprocess.run(cmd + [str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    rep["codes"] = {m["code"] for m in rep["messages"] if m["severity"] <= 1}
    return rep


class GltfBuilder:
    """A small glTF document assembled from numpy arrays (one embedded buffer), for generated cases."""

    def __init__(self) -> None:
        self.doc: dict = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}]}
        self.blob = bytearray()

    def add(self, key: str, item: dict) -> int:
        self.doc.setdefault(key, []).append(item)
        return len(self.doc[key]) - 1

    def accessor(
        self, arr, ctype: int = 5126, kind: str | None = None, minmax: bool = False
    ) -> int:
        dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[ctype]
        a = np.ascontiguousarray(np.asarray(arr, dtype=dtype))
        while len(self.blob) % 4:
            self.blob.append(0)
        view = self.add(
            "bufferViews", {"buffer": 0, "byteOffset": len(self.blob), "byteLength": a.nbytes}
        )
        self.blob += a.tobytes()
        width = 1 if a.ndim == 1 else a.shape[1]
        acc = {
            "bufferView": view,
            "componentType": ctype,
            "count": int(a.shape[0]),
            "type": kind or {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}[width],
        }
        if minmax:
            m = a.reshape(a.shape[0], -1)
            acc["min"], acc["max"] = m.min(0).tolist(), m.max(0).tolist()
        return self.add("accessors", acc)

    def save_glb(self, path: Path) -> Path:
        import struct

        self.doc["buffers"] = [{"byteLength": len(self.blob)}]
        text = json.dumps(self.doc).encode()
        text += b" " * ((-len(text)) % 4)
        blob = bytes(self.blob) + b"\0" * ((-len(self.blob)) % 4)
        body = (
            struct.pack("<II", len(text), 0x4E4F534A)
            + text
            + struct.pack("<II", len(blob), 0x004E4942)
            + blob
        )
        path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        return path

    def save(self, path: Path) -> Path:
        import base64

        self.doc["buffers"] = [
            {
                "byteLength": len(self.blob),
                "uri": "data:application/octet-stream;base64,"
                + base64.b64encode(bytes(self.blob)).decode(),
            }
        ]
        path.write_text(json.dumps(self.doc))
        return path
