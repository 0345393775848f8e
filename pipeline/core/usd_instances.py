"""Mesh reuse in USD: a mesh shown by several nodes is one prototype (under the class prim
``/<root>/Prototypes``) referenced by instanceable prims; a point instancer's meshes are the
prototypes of a UsdGeomPointInstancer. Stages author on the prototype, so an edit reaches every
instance (``authoring_prim`` finds the prototype prim behind an instance proxy)."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from suture.pipeline.core.model import Asset, PointInstancer

PROTOTYPES = "Prototypes"


def instanced_groups(asset: Asset) -> dict[tuple[int, str], list[int]]:
    """(node, glTF mesh group) -> mesh indices, for meshes that several nodes show."""
    drawn = {m for inst in asset.instancers for m in inst.meshes}
    out: dict[tuple[int, str], list[int]] = {}
    for i, m in enumerate(asset.meshes):
        if m.instances and i not in drawn and m.skin is None and not m.morph_targets:
            out.setdefault((m.node, m.group or f"#{i}"), []).append(i)
    return out


def prototypes_scope(stage: Usd.Stage, root: Sdf.Path) -> Sdf.Path:
    """The class prim holding the prototypes (abstract: not drawn, not traversed by default)."""
    return stage.CreateClassPrim(root.AppendChild(PROTOTYPES)).GetPath()


def place(stage: Usd.Stage, path: Sdf.Path, prototype: Sdf.Path) -> Usd.Prim:
    """Makes ``path`` (an Xform, defined if needed) an instanceable reference to ``prototype``."""
    prim = (
        UsdGeom.Xform.Define(stage, path).GetPrim()
        if not stage.GetPrimAtPath(path)
        else stage.GetPrimAtPath(path)
    )
    prim.GetReferences().AddInternalReference(prototype)
    prim.SetInstanceable(True)
    return prim


def write_point_instancer(
    stage: Usd.Stage, path: Sdf.Path, inst: PointInstancer
) -> tuple[UsdGeom.PointInstancer, Sdf.Path]:
    """The PointInstancer prim and the prototype Xform (under it) its meshes go in."""
    pi = UsdGeom.PointInstancer.Define(stage, path)
    proto = UsdGeom.Xform.Define(
        stage, path.AppendChild(PROTOTYPES).AppendChild("prototype")
    ).GetPath()
    pi.CreatePrototypesRel().SetTargets([proto])
    n = len(inst.translations)
    pi.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.zeros(n, dtype=np.int32)))
    pi.CreatePositionsAttr(
        Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(inst.translations.astype(np.float32)))
    )
    q = inst.rotations
    pi.CreateOrientationsfAttr(
        Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in q])
    )
    pi.CreateScalesAttr(
        Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(inst.scales.astype(np.float32)))
    )
    inst.path = str(path)
    return pi, proto


def read_point_instancer(
    pi: UsdGeom.PointInstancer, time
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(proto indices, translations, rotations xyzw, scales) of a PointInstancer."""
    pos = np.asarray(pi.GetPositionsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    n = len(pos)
    idx = np.asarray(pi.GetProtoIndicesAttr().Get(time) or [], dtype=np.int64)
    rot = (
        pi.GetOrientationsfAttr().Get(time)
        if pi.GetOrientationsfAttr().HasValue()
        else pi.GetOrientationsAttr().Get(time)
    )
    rot = (
        np.array([[*q.GetImaginary(), q.GetReal()] for q in rot], dtype=np.float64)
        if rot is not None and len(rot) == n
        else np.tile([0.0, 0, 0, 1], (n, 1))
    )
    sc = pi.GetScalesAttr().Get(time)
    sc = (
        np.asarray(sc, dtype=np.float64).reshape(-1, 3)
        if sc is not None and len(sc) == n
        else np.ones((n, 3))
    )
    return idx, pos, rot, sc


def authoring_prim(prim: Usd.Prim) -> Usd.Prim:
    """The prim to author on for ``prim``: itself, or for an instance proxy the prototype prim its
    instance references (edits there reach every instance)."""
    if not prim.IsInstanceProxy():
        return prim
    root = prim
    while root and not root.IsInstance():
        root = root.GetParent()
    for spec in root.GetPrimStack():
        items = spec.referenceList.GetAddedOrExplicitItems() if spec.hasReferences else []
        for ref in items:
            if not ref.assetPath and ref.primPath:
                rel = prim.GetPath().MakeRelativePath(root.GetPath())
                target = prim.GetStage().GetPrimAtPath(ref.primPath.AppendPath(rel))
                if target:
                    return target
    return prim


def mesh_prims(stage: Usd.Stage, root: Usd.Prim | None = None) -> list[tuple[Usd.Prim, Usd.Prim]]:
    """(prim to author on, prim as placed) of every mesh, each prototype once (at its first
    placement), instances and point-instancer prototypes included."""
    start = root or stage.GetPseudoRoot()
    seen: set[Sdf.Path] = set()
    out = []
    for prim in Usd.PrimRange(start, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        target = authoring_prim(prim)
        if target.GetPath() in seen:
            continue
        seen.add(target.GetPath())
        out.append((target, prim))
    return out
