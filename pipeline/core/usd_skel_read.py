"""UsdSkel and xformOp animation of a composed stage back into the asset model (the reverse of
``usd_skel``): Skeletons become joint nodes and skins, BlendShapes morph targets, SkelAnimations
and time-sampled transforms channels, one clip per variant of the ``animation`` variant set."""

from __future__ import annotations

import json

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt
from suture.pipeline.core.model import Animation, Asset, Channel, Indexed, MorphTarget, Node, Skin
from suture.pipeline.core.transforms import decompose
from suture.pipeline.core.usd_skel import ANIMATION_VSET, CLIP_VARIANTS, KEYS

MAX_INFLUENCES = 8


_QUAT_ARRAYS = (Vt.QuatfArray, Vt.QuatdArray, Vt.QuathArray)
_VEC3_ARRAYS = (Vt.Vec3fArray, Vt.Vec3dArray, Vt.Vec3hArray)


def _quats(values) -> np.ndarray:
    """Gf quaternions as (n, 4) xyzw (a Vt array of them is laid out so: imaginary, then real)."""
    if isinstance(values, _QUAT_ARRAYS):  # the same numbers without a Python object per element
        return np.asarray(values).astype(np.float64).reshape(-1, 4)
    return np.array([[*q.GetImaginary(), q.GetReal()] for q in values], dtype=np.float64).reshape(
        -1, 4
    )


def _vec(values, width: int = 3) -> np.ndarray:
    if width == 3 and isinstance(values, _VEC3_ARRAYS):
        return np.asarray(values).astype(np.float64).reshape(-1, 3)
    return np.array([list(v) for v in values], dtype=np.float64).reshape(-1, width)


def mesh_skinning(prim: Usd.Prim, npoints: int, warnings: list[str]):
    """(joint indices, weights) per point, each (npoints, 4 or 8), of a skinned mesh, or None."""
    binding = UsdSkel.BindingAPI(prim)
    if not prim.HasAPI(UsdSkel.BindingAPI):
        return None
    ji, jw = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
    if not ji or not jw or not ji.HasValue() or not jw.HasValue():
        return None
    k = ji.GetElementSize()
    idx = np.asarray(ji.Get(), dtype=np.int64)
    w = np.asarray(jw.Get(), dtype=np.float64)
    if k < 1 or len(idx) != len(w) or len(idx) % k:
        warnings.append(
            f"mesh {prim.GetPath()}: jointIndices and jointWeights disagree; skin dropped"
        )
        return None
    idx, w = idx.reshape(-1, k), w.reshape(-1, k)
    if ji.GetInterpolation() == UsdGeom.Tokens.constant:  # a rigid binding
        idx, w = np.repeat(idx[:1], npoints, axis=0), np.repeat(w[:1], npoints, axis=0)
    if len(idx) != npoints:
        warnings.append(
            f"mesh {prim.GetPath()}: {len(idx)} joint influences for {npoints} points; skin dropped"
        )
        return None
    if k > MAX_INFLUENCES:
        order = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
        idx, w = np.take_along_axis(idx, order, 1), np.take_along_axis(w, order, 1)
        warnings.append(f"mesh {prim.GetPath()}: {k} influences per point, kept the 8 strongest")
        k = MAX_INFLUENCES
    width = 4 if k <= 4 else 8
    if k < width:
        idx = np.hstack([idx, np.zeros((len(idx), width - k), np.int64)])
        w = np.hstack([w, np.zeros((len(w), width - k))])
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 0, w / np.where(total > 0, total, 1), np.eye(width)[0])
    idx = np.where(w > 0, idx, 0)
    return idx.astype(np.int32), w.astype(np.float32)


def blend_shapes(
    prim: Usd.Prim, npoints: int, corner_points: np.ndarray, warnings
) -> list[MorphTarget]:
    """The mesh's BlendShapes as morph targets (per-point offsets, per-corner normal offsets)."""
    binding = UsdSkel.BindingAPI(prim)
    if not prim.HasAPI(UsdSkel.BindingAPI):
        return []
    targets = (
        binding.GetBlendShapeTargetsRel().GetTargets() if binding.GetBlendShapeTargetsRel() else []
    )
    out = []
    for path in targets:
        shape = UsdSkel.BlendShape(prim.GetStage().GetPrimAtPath(path))
        if not shape:
            continue
        dense = np.zeros((npoints, 3))
        offsets = _vec(shape.GetOffsetsAttr().Get() or [])
        pi = shape.GetPointIndicesAttr().Get()
        at = np.asarray(pi, dtype=np.int64) if pi else np.arange(len(offsets))
        if len(at) != len(offsets) or (len(at) and (at.min() < 0 or at.max() >= npoints)):
            warnings.append(f"blend shape {path}: pointIndices do not match its offsets; dropped")
            continue
        dense[at] = offsets
        normals = None
        p = shape.GetPrim()
        exact = p.GetAttribute("suture:normalOffsets")
        if exact and exact.HasValue():
            normals = Indexed(
                np.asarray(exact.Get(), dtype=np.float32),
                np.asarray(p.GetAttribute("suture:normalOffsetIndices").Get(), dtype=np.int32),
            )
        elif shape.GetNormalOffsetsAttr().HasValue():
            n = np.zeros((npoints, 3), dtype=np.float32)
            n[at] = _vec(shape.GetNormalOffsetsAttr().Get())
            normals = Indexed(n, corner_points.astype(np.int32))
        between = []
        for ib in sorted(shape.GetInbetweens(), key=lambda ib: ib.GetWeight()):
            offs = _vec(ib.GetOffsets() or [])
            if len(offs) != len(at):
                warnings.append(
                    f"blend shape {path}: inbetween {ib.GetAttr().GetName()} has {len(offs)} "
                    f"offsets for {len(at)} points; dropped"
                )
                continue
            full = np.zeros((npoints, 3))
            full[at] = offs
            between.append((float(ib.GetWeight()), full))
            if ib.GetNormalOffsetsAttr().HasValue():
                warnings.append(f"blend shape {path}: inbetween normal offsets not carried")
        name = p.GetCustomDataByKey("suture:targetName") or p.GetName()
        out.append(MorphTarget(str(name), dense, normals, between))
    return out


class SkelReader:
    """Skeletons met through the meshes bound to them, and the stage's clips."""

    def __init__(self, stage: Usd.Stage, asset: Asset, node_of) -> None:
        self.stage = stage
        self.asset = asset
        self.node_of = node_of  # prim -> node index (creating the node), -1 above the asset
        self.skeletons: dict[Sdf.Path, tuple[list[int], list[str]]] = {}
        self.skins: dict[tuple, int] = {}
        self.bound: list[tuple[int, Usd.Prim, UsdSkel.Skeleton]] = []  # (mesh, prim, skeleton)

    def skeleton_of(self, prim: Usd.Prim) -> UsdSkel.Skeleton | None:
        if not prim.HasAPI(UsdSkel.BindingAPI):
            return None
        skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
        return skel if skel else None

    def joint_nodes(self, skel: UsdSkel.Skeleton) -> tuple[list[int], list[str]]:
        """Model nodes of the Skeleton's joints (created on first use), and its joint tokens."""
        path = skel.GetPath()
        if path in self.skeletons:
            return self.skeletons[path]
        tokens = [str(t) for t in (skel.GetJointsAttr().Get() or [])]
        rest = skel.GetRestTransformsAttr().Get()
        if rest is None or len(rest) != len(tokens):
            bind = skel.GetBindTransformsAttr().Get()
            rest = (
                _rest_from_bind(tokens, bind)
                if bind is not None and len(bind) == len(tokens)
                else None
            )
        local = UsdGeom.Xformable(skel.GetPrim()).GetLocalTransformation()
        base = (
            self.node_of(skel.GetPrim())
            if not np.allclose(np.asarray(local), np.eye(4))
            else self.node_of(skel.GetPrim().GetParent())
        )
        index = {t: k for k, t in enumerate(tokens)}
        nodes = []
        for k, t in enumerate(tokens):
            parent_token = t.rpartition("/")[0]
            parent = nodes[index[parent_token]] if parent_token in index else base
            matrix = np.asarray(rest[k], dtype=np.float64) if rest is not None else np.eye(4)
            self.asset.nodes.append(Node(name=t.rpartition("/")[2], matrix=matrix, parent=parent))
            nodes.append(len(self.asset.nodes) - 1)
        self.skeletons[path] = (nodes, tokens)
        return nodes, tokens

    def skin_for(self, prim: Usd.Prim, skel: UsdSkel.Skeleton) -> int:
        """The model skin of a mesh bound to ``skel`` (one per joint order and geomBindTransform)."""
        nodes, tokens = self.joint_nodes(skel)
        binding = UsdSkel.BindingAPI(prim)
        order = binding.GetJointsAttr().Get() if binding.GetJointsAttr() else None
        order = [str(t) for t in order] if order else tokens
        index = {t: k for k, t in enumerate(tokens)}
        missing = [t for t in order if t not in index]
        if missing:
            raise ValueError(f"skel:joints names joints the skeleton lacks: {missing[:3]}")
        g = binding.GetGeomBindTransformAttr().Get() if binding.GetGeomBindTransformAttr() else None
        g = np.asarray(g, dtype=np.float64) if g is not None else np.eye(4)
        key = (str(skel.GetPath()), tuple(order), g.tobytes())
        if key not in self.skins:
            bind = skel.GetBindTransformsAttr().Get()
            ibm = np.stack(
                [g @ np.linalg.inv(np.asarray(bind[index[t]], dtype=np.float64)) for t in order]
            )
            p = skel.GetPrim()
            name = p.GetCustomDataByKey("suture:skinName") or p.GetName()
            root = p.GetCustomDataByKey("suture:skeletonRoot")
            joints = [nodes[index[t]] for t in order]
            self.asset.skins.append(
                Skin(
                    name=str(name),
                    joints=joints,
                    inverse_bind=ibm,
                    skeleton=nodes[index[root]] if root in index else -1,
                    path=str(skel.GetPath()),
                )
            )
            self.skins[key] = len(self.asset.skins) - 1
        return self.skins[key]

    def read_animations(self, animated_prims: list[Usd.Prim], node_index) -> None:
        """Every clip: the selected variant's, or one per variant of the ``animation`` set."""
        root = self.stage.GetDefaultPrim()
        vsets = root.GetVariantSets() if root else None
        names = clip_variants(self.stage) or [None]
        labels = list(root.GetCustomDataByKey("suture:clipNames") or []) if root else []
        if names[0] is None:
            clip = self._clip(animated_prims, node_index, labels[0] if labels else "animation")
            if clip.channels:
                self.asset.animations.append(clip)
            return
        vset = vsets.GetVariantSet(ANIMATION_VSET)
        chosen = vset.GetVariantSelection()
        session = self.stage.GetSessionLayer()
        with Usd.EditContext(self.stage, session):
            for i, name in enumerate(names):
                vset.SetVariantSelection(name)
                prims = [self.stage.GetPrimAtPath(p.GetPath()) for p in animated_prims]
                label = labels[i] if i < len(labels) else name
                self.asset.animations.append(self._clip(prims, node_index, label))
            vset.SetVariantSelection(chosen)
        session.Clear()

    def _clip(self, prims: list[Usd.Prim], node_index, name: str) -> Animation:
        anim = Animation(name=str(name))
        tcps = self.stage.GetTimeCodesPerSecond()
        for path, (nodes, tokens) in self.skeletons.items():
            sa = self.animation_of(path)
            if sa:
                self._skel_channels(sa, nodes, tokens, tcps, anim)
        for prim in prims:
            self._node_channels(prim, node_index[prim.GetPath()], tcps, anim)
        for path in self.bound_skeletons():
            sa = self.animation_of(path)
            if sa:
                self._weight_channels(sa, path, tcps, anim)
        return anim

    def animation_of(self, skel_path: Sdf.Path) -> UsdSkel.Animation | None:
        prim = self.stage.GetPrimAtPath(skel_path)
        src = UsdSkel.BindingAPI(prim).GetAnimationSource() if prim else None
        return UsdSkel.Animation(src) if src else None

    def bound_skeletons(self) -> list[Sdf.Path]:
        return sorted({skel.GetPath() for _, _, skel in self.bound})

    def default_weights(self) -> None:
        """Each morphed mesh's weights when nothing animates them (the animation's defaults)."""
        for mesh_i, prim, skel in self.bound:
            mesh = self.asset.meshes[mesh_i]
            if not mesh.morph_targets:
                continue
            mesh.morph_weights = np.zeros(len(mesh.morph_targets))
            sa = self.animation_of(skel.GetPath())
            if not sa or not sa.GetBlendShapeWeightsAttr().HasValue():
                continue
            shapes = [str(t) for t in (sa.GetBlendShapesAttr().Get() or [])]
            values = sa.GetBlendShapeWeightsAttr().Get(Usd.TimeCode.Default())
            if values is None:
                continue
            index = {t: k for k, t in enumerate(shapes)}
            tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get() or []
            for k, t in enumerate(tokens[: len(mesh.morph_targets)]):
                if str(t) in index:
                    mesh.morph_weights[k] = float(values[index[str(t)]])

    def _skel_channels(self, sa: UsdSkel.Animation, nodes, tokens, tcps, anim: Animation) -> None:
        if not sa:
            return
        joints = [str(t) for t in (sa.GetJointsAttr().Get() or [])]
        index = {t: k for k, t in enumerate(tokens)}
        keys = _keys(sa.GetPrim())
        attrs = {
            "translation": (sa.GetTranslationsAttr(), _vec),
            "rotation": (sa.GetRotationsAttr(), _quats),
            "scale": (sa.GetScalesAttr(), _vec),
        }
        for path, (attr, conv) in attrs.items():
            if not attr or attr.GetNumTimeSamples() == 0:
                continue
            samples = attr.GetTimeSamples()
            converted: dict[float, np.ndarray] = {}  # each time's joint array, read once

            def at(time: float, attr=attr, conv=conv, converted=converted) -> np.ndarray:
                if time not in converted:
                    converted[time] = conv(attr.Get(time))
                return converted[time]

            for k, t in enumerate(joints):
                if t not in index:
                    continue
                node = nodes[index[t]]
                key = keys.get(f"{t}|{path}")
                if keys and key is None:
                    continue
                times = np.asarray(key["times"]) if key else np.asarray(samples) / tcps
                values = np.stack([at(float(s * tcps))[k] for s in times])
                if (
                    key is None
                    and np.allclose(values, values[0])
                    and _matches_rest(self.asset.nodes[node].matrix, path, values[0])
                ):
                    continue
                interp = key["interpolation"] if key else "LINEAR"
                anim.channels.append(Channel(node, path, times.astype(np.float64), values, interp))

    def _weight_channels(self, sa: UsdSkel.Animation, skel_path, tcps, anim: Animation) -> None:
        """One weights channel per node whose meshes' blend shapes the animation drives."""
        attr = sa.GetBlendShapeWeightsAttr()
        if not attr or attr.GetNumTimeSamples() == 0:
            return
        index = {str(t): k for k, t in enumerate(sa.GetBlendShapesAttr().Get() or [])}
        keys = _keys(sa.GetPrim())
        done: set[int] = set()
        for mesh_i, prim, skel in self.bound:
            mesh = self.asset.meshes[mesh_i]
            tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get() or []
            cols = [index.get(str(t)) for t in tokens]
            if skel.GetPath() != skel_path or not mesh.morph_targets or None in cols:
                continue
            if mesh.node < 0:  # glTF animates weights on a node: give the mesh one of its own
                self.asset.nodes.append(Node(name=f"{prim.GetName()}_node"))
                mesh.node = len(self.asset.nodes) - 1
            if mesh.node in done:
                continue
            done.add(mesh.node)
            key = keys.get(f"{self.asset.nodes[mesh.node].path}|weights")
            times = np.asarray(key["times"]) if key else np.asarray(attr.GetTimeSamples()) / tcps
            values = np.stack([np.asarray(attr.Get(float(t * tcps)))[cols] for t in times])
            interp = key["interpolation"] if key else "LINEAR"
            anim.channels.append(
                Channel(
                    mesh.node,
                    "weights",
                    times.astype(np.float64),
                    values.astype(np.float64),
                    interp,
                )
            )

    def _node_channels(self, prim: Usd.Prim, node: int, tcps, anim: Animation) -> None:
        xf = UsdGeom.Xformable(prim)
        ops = xf.GetOrderedXformOps()
        keys = _keys(prim)
        kinds = {
            UsdGeom.XformOp.TypeTranslate: "translation",
            UsdGeom.XformOp.TypeOrient: "rotation",
            UsdGeom.XformOp.TypeScale: "scale",
        }
        if all(op.GetOpType() in kinds for op in ops) and len(
            {op.GetOpType() for op in ops}
        ) == len(ops):
            for op in ops:
                path = kinds[op.GetOpType()]
                if op.GetNumTimeSamples() == 0:
                    continue
                key = keys.get(path)
                times = np.asarray(key["times"]) if key else np.asarray(op.GetTimeSamples()) / tcps
                conv = _quats if path == "rotation" else _vec
                values = np.concatenate([conv([op.Get(float(t * tcps))]) for t in times])
                interp = key["interpolation"] if key else "LINEAR"
                anim.channels.append(Channel(node, path, times.astype(np.float64), values, interp))
            return
        times = np.asarray(xf.GetTimeSamples()) / tcps  # other ops: the local matrix, decomposed
        trs = [decompose(np.asarray(xf.GetLocalTransformation(float(t * tcps)))) for t in times]
        for k, path in enumerate(("translation", "rotation", "scale")):
            values = np.stack([v[k] for v in trs])
            anim.channels.append(Channel(node, path, times.astype(np.float64), values, "LINEAR"))


def clip_variants(stage: Usd.Stage) -> list[str]:
    """The ``animation`` variants in clip order (as suture wrote them, else USD's sorted order)."""
    root = stage.GetDefaultPrim()
    if not root or not root.GetVariantSets().HasVariantSet(ANIMATION_VSET):
        return []
    names = list(root.GetVariantSets().GetVariantSet(ANIMATION_VSET).GetVariantNames())
    order = [str(n) for n in (root.GetCustomDataByKey(CLIP_VARIANTS) or [])]
    return order if sorted(order) == sorted(names) else names


def _keys(prim: Usd.Prim) -> dict:
    raw = prim.GetCustomDataByKey(KEYS)
    return json.loads(raw) if isinstance(raw, str) and raw else {}


def _matches_rest(matrix: np.ndarray, path: str, value: np.ndarray) -> bool:
    t, r, s = decompose(matrix)
    rest = {"translation": t, "rotation": r, "scale": s}[path]
    if path == "rotation" and np.dot(rest, value) < 0:
        value = -value
    return bool(np.allclose(rest, value, atol=1e-6))


def _rest_from_bind(tokens: list[str], bind) -> list[np.ndarray]:
    """Joint-local rest transforms from skel-space bind transforms (when restTransforms is unset)."""
    index = {t: k for k, t in enumerate(tokens)}
    out = []
    for k, t in enumerate(tokens):
        b = np.asarray(bind[k], dtype=np.float64)
        parent = index.get(t.rpartition("/")[0])
        out.append(b @ np.linalg.inv(np.asarray(bind[parent])) if parent is not None else b)
    return out
