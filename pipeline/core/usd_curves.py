"""glTF point and line primitives as ``UsdGeomPoints`` and linear ``UsdGeomBasisCurves``, and back.

A glTF LINES primitive is one two-point curve per segment, a LINE_STRIP one open curve and a
LINE_LOOP one periodic curve, so each comes back in its own mode; USD's cubic curves are not
carried (their shape is not a polyline)."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from suture.pipeline.core.model import Curves


def _vec3f(values: np.ndarray) -> Vt.Vec3fArray:
    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32))


def write_curves(stage: Usd.Stage, path: Sdf.Path, c: Curves) -> Usd.Prim:
    """Defines the Points or BasisCurves prim of ``c`` at ``path``."""
    n = len(c.points)
    if c.mode == 0:
        g = UsdGeom.Points.Define(stage, path)
    else:
        g = UsdGeom.BasisCurves.Define(stage, path)
        g.CreateTypeAttr(UsdGeom.Tokens.linear)
        if c.mode == 1:
            counts = [2] * (n // 2)
        else:
            counts = [n]
        g.CreateCurveVertexCountsAttr(Vt.IntArray(counts))
        g.CreateWrapAttr(UsdGeom.Tokens.periodic if c.mode == 2 else UsdGeom.Tokens.nonperiodic)
    g.CreatePointsAttr(_vec3f(c.points))
    g.GetPrim().SetCustomDataByKey("suture:gltfMode", int(c.mode))
    lo, hi = (c.points.min(axis=0), c.points.max(axis=0)) if n else (np.zeros(3), np.zeros(3))
    g.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    if c.colors is not None:
        pv = g.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
        pv.Set(_vec3f(c.colors[:, :3]))
        if c.colors.shape[1] == 4:
            alpha = np.ascontiguousarray(c.colors[:, 3], dtype=np.float32)
            g.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.vertex).Set(Vt.FloatArray.FromNumpy(alpha))
    return g.GetPrim()


def read_curves(prim: Usd.Prim, time: Usd.TimeCode) -> Curves | str:
    """The Curves of a Points or BasisCurves prim, or why it cannot be carried."""
    g = UsdGeom.PointBased(prim)
    pts = g.GetPointsAttr().Get(time)
    points = np.asarray(pts if pts is not None else [], dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(points)):
        return "points with NaN/Inf values"
    colors = None
    color = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if color and color.HasValue() and color.GetInterpolation() in ("vertex", "varying"):
        values = np.asarray(color.ComputeFlattened(time), dtype=np.float32).reshape(-1, 3)
        if len(values) == len(points):
            colors = values
            opacity = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayOpacity")
            if opacity and opacity.HasValue():
                alpha = np.asarray(opacity.ComputeFlattened(time), dtype=np.float32)
                if len(alpha) == len(points):
                    colors = np.hstack([colors, alpha[:, None]])
    if prim.IsA(UsdGeom.Points):
        return Curves(name=prim.GetName(), mode=0, points=points, colors=colors)
    curves = UsdGeom.BasisCurves(prim)
    if curves.GetTypeAttr().Get(time) != UsdGeom.Tokens.linear:
        return "cubic BasisCurves"
    counts = np.asarray(curves.GetCurveVertexCountsAttr().Get(time) or [], dtype=np.int64)
    if counts.sum() != len(points) or (counts < 2).any():
        return "BasisCurves whose curveVertexCounts do not match their points"
    periodic = curves.GetWrapAttr().Get(time) == UsdGeom.Tokens.periodic
    mode = prim.GetCustomDataByKey("suture:gltfMode")
    if mode == 1 and not periodic and (counts == 2).all():
        return Curves(prim.GetName(), 1, points, colors)
    if len(counts) == 1:  # one polyline: a strip, or a loop
        return Curves(prim.GetName(), 2 if periodic else 3, points, colors)
    # several polylines: their segments as LINES
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    order = []
    for s, k in zip(starts.tolist(), counts.tolist(), strict=True):
        ring = list(range(s, s + k)) + ([s] if periodic else [])
        for a, b in zip(ring[:-1], ring[1:], strict=True):
            order += [a, b]
    order = np.asarray(order, dtype=np.int64)
    return Curves(prim.GetName(), 1, points[order], None if colors is None else colors[order])
