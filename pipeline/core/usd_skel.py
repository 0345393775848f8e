"""Skins, morph targets and animation of the asset model as UsdSkel and xformOp time samples.

Layout (row-vector matrices, as USD):

* a skin's Skeleton is a child of the prim of P, the node above its joints (or of Geom), so
  skeleton space is P's space; its joints are the skin's joints plus any node between them and
  P, parents first; ``bindTransforms`` are ``inverse(IBM) @ inverse(world(P))`` and a skinned
  mesh's ``geomBindTransform`` is ``inverse(world(P))``, so UsdSkel's skinning gives glTF's
  ``sum(w * p @ IBM @ world(joint))`` exactly;
* the SkelRoot is the lowest common ancestor of the Skeleton and its meshes (Geom when there is
  none; nested candidates merge into the outer one);
* a mesh with morph targets and no skin is bound to a Skeleton without joints beside it, which
  only carries the weights;
* each clip is a variant of the ``animation`` variant set on the default prim (the first
  selected) when there are several, authored directly when there is one: SkelAnimation
  samples for joints and blend-shape weights, translate/orient/scale op samples for other
  nodes. STEP keys are held by an extra sample ``STEP_EPSILON`` time codes before the next
  key; CUBICSPLINE keys are sampled at the asset's frame rate. Every channel's key times and
  interpolation are kept in the prim's ``suture:animationKeys`` customData so a glTF export
  writes the keys as they were.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt
from suture.pipeline.core.model import Animation, Asset, Channel, Mesh
from suture.pipeline.core.names import unique
from suture.pipeline.core.transforms import sample

STEP_EPSILON = 1e-3  # time codes
ANIMATION_VSET = "animation"
KEYS = "suture:animationKeys"
CLIP_VARIANTS = "suture:clipVariants"  # customData on the default prim: the variants in clip order
SKIN_JOINT = "suture:skinJoint"  # customData on a Skeleton: which of its joints the skin lists


@dataclass
class SkelPlan:
    """One Skeleton to write: its joints (model nodes, parents first) and where it goes."""

    name: str
    parent: int  # the node P whose prim holds the Skeleton (-1: Geom)
    joints: list[int]
    tokens: list[str]
    skin: int = -1  # -1: a joint-less skeleton carrying blend-shape weights
    meshes: list[int] = field(default_factory=list)
    root: int = -1  # the SkelRoot node (-1: Geom)
    path: Sdf.Path | None = None
    blend_tokens: dict[int, list[str]] = field(default_factory=dict)  # mesh -> its tokens


def _ancestors(asset: Asset, node: int) -> list[int]:
    """node, its parent, ... up to a root (empty for -1)."""
    out = []
    while node >= 0:
        out.append(node)
        node = asset.nodes[node].parent
    return out


def _lca(asset: Asset, nodes: list[int]) -> int:
    chains = [_ancestors(asset, n) for n in nodes]
    if not chains or any(not c for c in chains):
        return -1
    common = set(chains[0]).intersection(*map(set, chains[1:]))
    return next((n for n in chains[0] if n in common), -1)


def plan_skeletons(asset: Asset) -> list[SkelPlan]:
    """The Skeletons the asset needs: one per skin, one per morphed mesh group without a skin."""
    plans = []
    for s, skin in enumerate(asset.skins):
        lca = _lca(asset, skin.joints)
        parent = asset.nodes[lca].parent if lca in skin.joints else lca
        joints: set[int] = set()
        for j in skin.joints:
            for a in _ancestors(asset, j):
                if a == parent:
                    break
                joints.add(a)
        order = sorted(joints)  # the model lists parents before children
        plans.append(
            SkelPlan(
                name=Tf.MakeValidIdentifier(skin.name or f"skin_{s}"),
                parent=parent,
                joints=order,
                tokens=_joint_tokens(asset, order),
                skin=s,
            )
        )
    by_skin = {p.skin: p for p in plans}
    morph_plans: dict[int, SkelPlan] = {}
    for i, mesh in enumerate(asset.meshes):
        if mesh.skin is not None:
            by_skin[mesh.skin.skin].meshes.append(i)
        elif mesh.morph_targets:
            plan = morph_plans.get(mesh.node)
            if plan is None:
                plan = SkelPlan(name="Morphs", parent=mesh.node, joints=[], tokens=[])
                morph_plans[mesh.node] = plan
                plans.append(plan)
            plan.meshes.append(i)
    for plan in plans:
        nodes = [plan.parent] + [asset.meshes[m].node for m in plan.meshes]
        plan.root = -1 if -1 in nodes else _lca(asset, nodes)
    roots = {p.root for p in plans}
    for plan in plans:  # SkelRoots do not nest: every plan uses its outermost candidate
        outer = [a for a in _ancestors(asset, plan.root) if a in roots]
        plan.root = -1 if -1 in roots else outer[-1]
    return plans


def _joint_tokens(asset: Asset, joints: list[int]) -> list[str]:
    """Joint paths ("Hips/Spine") from node names, unique among siblings."""
    index = {n: k for k, n in enumerate(joints)}
    tokens: list[str] = []
    taken: dict[str, set[str]] = {}
    for n in joints:
        parent = asset.nodes[n].parent
        prefix = tokens[index[parent]] + "/" if parent in index else ""
        used = taken.setdefault(prefix, set())
        tokens.append(prefix + unique(Tf.MakeValidIdentifier(asset.nodes[n].name or "joint"), used))
    return tokens


def _m4(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).tolist())


def _world(asset: Asset, node: int) -> np.ndarray:
    return asset.world_matrix(node) if node >= 0 else np.eye(4)


def write_skeletons(
    stage: Usd.Stage,
    asset: Asset,
    plans: list[SkelPlan],
    node_paths: list[Sdf.Path],
    geom: Sdf.Path,
    mesh_prims: dict[int, Usd.Prim],
) -> None:
    """Skeletons, their bindings and blend shapes; the SkelRoot prims are typed by the caller."""
    taken: dict[Sdf.Path, set[str]] = {}
    for plan in plans:
        parent = geom if plan.parent < 0 else node_paths[plan.parent]
        used = taken.setdefault(
            parent, {c.GetName() for c in stage.GetPrimAtPath(parent).GetChildren()}
        )
        plan.path = parent.AppendChild(unique(plan.name, used))
        skel = UsdSkel.Skeleton.Define(stage, plan.path)
        world_p = _world(asset, plan.parent)
        inv_p = np.linalg.inv(world_p)
        rest = [asset.nodes[j].matrix for j in plan.joints]
        bind = []
        skin = asset.skins[plan.skin] if plan.skin >= 0 else None
        ibm = {j: skin.inverse_bind[k] for k, j in enumerate(skin.joints)} if skin else {}
        for j in plan.joints:
            if j in ibm:
                bind.append(np.linalg.inv(ibm[j]) @ inv_p)
            else:  # a node between the skin's joints and P: its rest pose
                bind.append(asset.world_matrix(j) @ inv_p)
        skel.CreateJointsAttr(Vt.TokenArray(plan.tokens))
        skel.CreateJointNamesAttr(Vt.TokenArray([asset.nodes[j].name for j in plan.joints]))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_m4(m) for m in rest]))
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_m4(m) for m in bind]))
        if skin is not None:
            skin.path = str(plan.path)
            prim = skel.GetPrim()
            prim.SetCustomDataByKey("suture:skinName", skin.name)
            if skin.skeleton >= 0 and skin.skeleton in plan.joints:
                prim.SetCustomDataByKey(
                    "suture:skeletonRoot", plan.tokens[plan.joints.index(skin.skeleton)]
                )
        for m in plan.meshes:
            _bind_mesh(stage, asset, plan, m, mesh_prims[m], inv_p)


def _bind_mesh(
    stage: Usd.Stage, asset: Asset, plan: SkelPlan, m: int, prim: Usd.Prim, inv_p: np.ndarray
) -> None:
    mesh = asset.meshes[m]
    binding = UsdSkel.BindingAPI.Apply(prim)
    binding.CreateSkeletonRel().SetTargets([plan.path])
    if mesh.skin is not None:
        skin = asset.skins[mesh.skin.skin]
        k = mesh.skin.indices.shape[1]
        binding.CreateJointIndicesPrimvar(False, k).Set(
            Vt.IntArray.FromNumpy(
                np.ascontiguousarray(mesh.skin.indices.reshape(-1).astype(np.int32))
            )
        )
        binding.CreateJointWeightsPrimvar(False, k).Set(
            Vt.FloatArray.FromNumpy(
                np.ascontiguousarray(mesh.skin.weights.reshape(-1).astype(np.float32))
            )
        )
        binding.CreateGeomBindTransformAttr(_m4(inv_p))
        tokens = [plan.tokens[plan.joints.index(j)] for j in skin.joints]
        binding.CreateJointsAttr(Vt.TokenArray(tokens))
    if mesh.morph_targets:
        node_name = (
            Tf.MakeValidIdentifier(asset.nodes[mesh.node].name) if mesh.node >= 0 else "mesh"
        )
        names, tokens, targets = set(), [], []
        for t in mesh.morph_targets:
            name = unique(Tf.MakeValidIdentifier(t.name or "target"), names)
            shape = UsdSkel.BlendShape.Define(stage, prim.GetPath().AppendChild(name))
            shape.CreateOffsetsAttr(
                Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(t.points.astype(np.float32)))
            )
            if t.normals is not None:
                _normal_offsets(shape, t.normals, mesh)
            for k, (weight, offsets) in enumerate(t.inbetweens):
                ib = shape.CreateInbetween(f"inbetween_{k}")
                ib.SetWeight(float(weight))
                ib.SetOffsets(
                    Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(offsets.astype(np.float32)))
                )
            shape.GetPrim().SetCustomDataByKey("suture:targetName", t.name)
            tokens.append(f"{node_name}_{name}")
            targets.append(shape.GetPath())
        binding.CreateBlendShapesAttr(Vt.TokenArray(tokens))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
        plan.blend_tokens[m] = tokens


def _normal_offsets(shape: UsdSkel.BlendShape, normals, mesh: Mesh) -> None:
    """Per-point normalOffsets where every corner of a point agrees, else the per-corner values in
    ``suture:normalOffsets`` (+ indices), which UsdSkel does not apply but a glTF export keeps."""
    point_of_corner = mesh.triangles.reshape(-1)
    per_corner = normals.corners()
    dense = np.zeros((len(mesh.points), 3), dtype=np.float32)
    dense[point_of_corner] = per_corner
    if np.array_equal(dense[point_of_corner], per_corner):
        shape.CreateNormalOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(dense)))
        return
    prim = shape.GetPrim()
    prim.CreateAttribute("suture:normalOffsets", Sdf.ValueTypeNames.Vector3fArray, custom=True).Set(
        Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(normals.values.astype(np.float32)))
    )
    prim.CreateAttribute(
        "suture:normalOffsetIndices", Sdf.ValueTypeNames.IntArray, custom=True
    ).Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(normals.indices.astype(np.int32))))


def _key_times(ch: Channel, fps: float) -> tuple[np.ndarray, str]:
    """Seconds at which to author samples, and the interpolation the keys are kept as."""
    if ch.interpolation == "CUBICSPLINE":
        t0, t1 = float(ch.times[0]), float(ch.times[-1])
        n = int(np.floor((t1 - t0) * fps + 1e-9))
        grid = t0 + np.arange(n + 1) / fps
        return np.unique(np.concatenate([grid, [t1]])), "LINEAR"
    return ch.times, ch.interpolation


def _channel_value(ch: Channel, at_seconds: np.ndarray) -> np.ndarray:
    return sample(ch.times, ch.values, ch.interpolation, at_seconds, ch.path == "rotation")


class _Clip:
    """The samples of one clip: the union of its channels' key times, per property set."""

    def __init__(self, anim: Animation, fps: float) -> None:
        self.fps = fps
        self.channels: dict[tuple[int, str], Channel] = {(c.node, c.path): c for c in anim.channels}
        self.keys: dict[tuple[int, str], tuple[np.ndarray, str]] = {
            k: _key_times(c, fps) for k, c in self.channels.items()
        }

    def times(self, keys: list[tuple[int, str]]) -> np.ndarray:
        """Time codes where any of ``keys`` has a sample (STEP keys also just before each key)."""
        out = []
        for k in keys:
            if k not in self.keys:
                continue
            t, interp = self.keys[k]
            tc = t * self.fps
            out.append(tc)
            if interp == "STEP" and len(tc) > 1:
                out.append(tc[1:] - STEP_EPSILON)
        return np.unique(np.concatenate(out)) if out else np.zeros(0)

    def value(self, key: tuple[int, str], tc: np.ndarray, rest: np.ndarray) -> np.ndarray:
        ch = self.channels.get(key)
        if ch is None:
            return np.tile(rest, (len(tc), 1))
        return _channel_value(ch, tc / self.fps)

    def record(self, prim: Usd.Prim, keys: dict[str, tuple[int, str]]) -> None:
        """Stores each channel's key times (seconds) and interpolation on ``prim``."""
        out = {}
        for label, k in keys.items():
            if k in self.keys:
                t, interp = self.keys[k]
                out[label] = {"times": [float(x) for x in t], "interpolation": interp}
        if out:
            prim.SetCustomDataByKey(KEYS, json.dumps(out, sort_keys=True, separators=(",", ":")))


def _write_skel_animation(
    stage: Usd.Stage, asset: Asset, plan: SkelPlan, clip: _Clip | None
) -> None:
    anim = UsdSkel.Animation.Define(stage, plan.path.AppendChild("Animation"))
    trs = [asset.nodes[j].trs() for j in plan.joints]
    rest = {
        "translation": np.array([t for t, _, _ in trs]).reshape(-1, 3),
        "rotation": np.array([r for _, r, _ in trs]).reshape(-1, 4),
        "scale": np.array([s for _, _, s in trs]).reshape(-1, 3),
    }
    anim.CreateJointsAttr(Vt.TokenArray(plan.tokens))
    attrs = {
        "translation": (anim.CreateTranslationsAttr(), _vec3f),
        "rotation": (anim.CreateRotationsAttr(), _quatf),
        "scale": (anim.CreateScalesAttr(), _vec3h),
    }
    keys = {
        f"{plan.tokens[k]}|{path}": (j, path)
        for k, j in enumerate(plan.joints)
        for path in ("translation", "rotation", "scale")
    }
    for path, (attr, conv) in attrs.items():
        attr.Set(conv(rest[path]))
        if clip is None:
            continue
        tc = clip.times([(j, path) for j in plan.joints])
        if len(tc) == 0:
            continue
        cols = [clip.value((j, path), tc, rest[path][k]) for k, j in enumerate(plan.joints)]
        for i, t in enumerate(tc):
            attr.Set(conv(np.array([c[i] for c in cols])), Usd.TimeCode(float(t)))
    tokens = [t for m in plan.meshes for t in plan.blend_tokens.get(m, [])]
    if tokens:
        anim.CreateBlendShapesAttr(Vt.TokenArray(tokens))
        weights = anim.CreateBlendShapeWeightsAttr()
        defaults = np.concatenate(
            [asset.meshes[m].morph_weights for m in plan.meshes if m in plan.blend_tokens]
        )
        weights.Set(Vt.FloatArray.FromNumpy(defaults.astype(np.float32)))
        nodes = [asset.meshes[m].node for m in plan.meshes if m in plan.blend_tokens]
        counts = [len(plan.blend_tokens[m]) for m in plan.meshes if m in plan.blend_tokens]
        if clip is not None:
            tc = clip.times([(n, "weights") for n in set(nodes)])
            if len(tc):
                cols, start = [], 0
                for n, c in zip(nodes, counts, strict=True):
                    cols.append(clip.value((n, "weights"), tc, defaults[start : start + c]))
                    start += c
                block = np.hstack(cols)
                for i, t in enumerate(tc):
                    weights.Set(
                        Vt.FloatArray.FromNumpy(block[i].astype(np.float32)), Usd.TimeCode(float(t))
                    )
            for n in set(nodes):
                if n >= 0:
                    keys[f"{asset.nodes[n].path}|weights"] = (n, "weights")
    if clip is not None:
        clip.record(anim.GetPrim(), keys)
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath(plan.path)).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()]
    )


def _vec3f(a: np.ndarray):
    return Vt.Vec3fArray.FromNumpy(
        np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, 3))
    )


def _vec3h(a: np.ndarray):
    return Vt.Vec3hArray([Gf.Vec3h(*map(float, v)) for v in np.asarray(a).reshape(-1, 3)])


def _quatf(a: np.ndarray):
    q = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    return Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in q])


def animated_nodes(asset: Asset, plans: list[SkelPlan]) -> list[int]:
    """Nodes outside every Skeleton whose translation, rotation or scale some clip animates."""
    joints = {j for p in plans for j in p.joints}
    return sorted(
        {
            c.node
            for a in asset.animations
            for c in a.channels
            if c.path != "weights" and c.node not in joints
        }
    )


def add_trs_ops(xf: UsdGeom.Xformable) -> None:
    """translate/orient/scale ops, without values: each clip authors the rest pose and samples
    (an opinion outside the variants would be stronger than theirs)."""
    xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
    xf.AddOrientOp()
    xf.AddScaleOp()


def _write_node_samples(
    stage: Usd.Stage, asset: Asset, n: int, path: Sdf.Path, clip: _Clip | None
) -> None:
    prim = stage.GetPrimAtPath(path)
    t, r, s = asset.nodes[n].trs()
    ops = {
        "translation": ("xformOp:translate", lambda v: Gf.Vec3f(*map(float, v)), t),
        "rotation": ("xformOp:orient", lambda v: Gf.Quatf(float(v[3]), *map(float, v[:3])), r),
        "scale": ("xformOp:scale", lambda v: Gf.Vec3f(*map(float, v)), s),
    }
    for path_name, (op, conv, rest) in ops.items():
        attr = prim.GetAttribute(op)
        attr.Set(conv(rest))
        tc = clip.times([(n, path_name)]) if clip is not None else np.zeros(0)
        if len(tc) == 0:
            continue
        values = clip.value((n, path_name), tc, rest)
        for i, t_ in enumerate(tc):
            attr.Set(conv(values[i]), Usd.TimeCode(float(t_)))
    if clip is not None:
        clip.record(prim, {p: (n, p) for p in ops})


def write_animation(
    stage: Usd.Stage,
    asset: Asset,
    plans: list[SkelPlan],
    node_paths: list[Sdf.Path],
    root: Usd.Prim,
) -> None:
    """Every clip's samples (one variant each when there are several) and the stage's time range."""
    fps = float(asset.frames_per_second)
    nodes = animated_nodes(asset, plans)
    clips = [_Clip(a, fps) for a in asset.animations]

    def author(clip: _Clip | None) -> None:
        for plan in plans:
            _write_skel_animation(stage, asset, plan, clip)
        for n in nodes:
            _write_node_samples(stage, asset, n, node_paths[n], clip)

    if len(clips) <= 1:
        author(clips[0] if clips else None)
    else:  # everything animated lives in the variants: a value outside would be stronger
        vset = root.GetVariantSets().AddVariantSet(ANIMATION_VSET)
        names = _clip_names(asset)
        for clip, name in zip(clips, names, strict=True):
            vset.AddVariant(name)
            vset.SetVariantSelection(name)
            with vset.GetVariantEditContext():
                author(clip)
        vset.SetVariantSelection(names[0])
        root.SetCustomDataByKey(CLIP_VARIANTS, Vt.StringArray(names))  # USD lists variants sorted
    if clips:  # this layer's own rate, so its samples are not rescaled under the root layer
        stage.SetTimeCodesPerSecond(fps)
        root.SetCustomDataByKey(
            "suture:clipNames", Vt.StringArray([a.name for a in asset.animations])
        )


def set_time_range(stage: Usd.Stage, fps: float, start: float, end: float) -> None:
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(start))
    stage.SetEndTimeCode(float(end))


def _clip_names(asset: Asset) -> list[str]:
    out, used = [], set()
    for i, a in enumerate(asset.animations):
        out.append(unique(Tf.MakeValidIdentifier(a.name or f"animation_{i}"), used))
    return out
