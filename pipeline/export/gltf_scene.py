"""The glTF writer's parts beyond triangles: skin influences and morph targets of a primitive,
skins, animations, cameras and KHR_lights_punctual."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.model import Asset, Mesh, PointInstancer
from suture.pipeline.core.transforms import compose, decompose

FLOAT, UBYTE, USHORT = 5126, 5121, 5123
ARRAY_BUFFER = 34962


def skin_attributes(builder, mesh: Mesh, points: np.ndarray, attrs: dict) -> None:
    """JOINTS_n / WEIGHTS_n of the glTF vertices whose points are ``points``."""
    if mesh.skin is None:
        return
    j = mesh.skin.indices[points]
    w = mesh.skin.weights[points].astype(np.float32)
    w = w / w.sum(axis=1, keepdims=True)
    ctype, dtype = (UBYTE, np.uint8) if j.max(initial=0) < 256 else (USHORT, np.uint16)
    for n in range(j.shape[1] // 4):
        attrs[f"JOINTS_{n}"] = builder.accessor(
            j[:, 4 * n : 4 * n + 4].astype(dtype), ctype, ARRAY_BUFFER
        )
        attrs[f"WEIGHTS_{n}"] = builder.accessor(w[:, 4 * n : 4 * n + 4], FLOAT, ARRAY_BUFFER)


def morph_targets(builder, mesh: Mesh, points: np.ndarray, corner: np.ndarray) -> list[dict]:
    """The primitive's targets: POSITION offsets per vertex, NORMAL where the model has them."""
    out = []
    between = sum(len(t.inbetweens) for t in mesh.morph_targets)
    if between:
        builder.asset.warnings.append(
            f"mesh {mesh.name}: {between} blend-shape inbetween(s) not carried (glTF has none)"
        )
    for t in mesh.morph_targets:
        target = {
            "POSITION": builder.accessor(
                t.points[points].astype(np.float32), FLOAT, ARRAY_BUFFER, minmax=True
            )
        }
        if t.normals is not None:
            n = t.normals.values[t.normals.indices[corner]].astype(np.float32)
            target["NORMAL"] = builder.accessor(n, FLOAT, ARRAY_BUFFER)
        out.append(target)
    return out


def animated_nodes(asset: Asset) -> set[int]:
    """Nodes whose translation, rotation or scale a clip animates (glTF wants TRS on them)."""
    return {c.node for a in asset.animations for c in a.channels if c.path != "weights"}


def transform_fields(matrix: np.ndarray, animated: bool) -> dict:
    """A node's transform: TRS when it reproduces the matrix (or the node is animated, which
    glTF requires), else the matrix; nothing for the identity."""
    if np.array_equal(matrix, np.eye(4)):
        return {}
    t, r, s = decompose(matrix)
    if not animated and not np.allclose(compose(t, r, s), matrix, rtol=0, atol=1e-12):
        return {"matrix": [float(x) for x in matrix.reshape(-1)]}
    out = {}
    if np.any(t != 0):
        out["translation"] = [float(x) for x in t]
    if not np.allclose(r, [0, 0, 0, 1], atol=0, rtol=0):
        out["rotation"] = [float(x) for x in r]
    if np.any(s != 1):
        out["scale"] = [float(x) for x in s]
    return out


def gpu_instancing(builder, inst: PointInstancer) -> dict:
    """EXT_mesh_gpu_instancing of a point instancer: per-instance TRS accessors."""
    attrs = {
        "TRANSLATION": builder.accessor(inst.translations.astype(np.float32), FLOAT, None),
        "ROTATION": builder.accessor(inst.rotations.astype(np.float32), FLOAT, None),
        "SCALE": builder.accessor(inst.scales.astype(np.float32), FLOAT, None),
    }
    return {"attributes": attrs}


def skins(builder, asset: Asset) -> list[dict]:
    out = []
    for skin in asset.skins:
        ibm = skin.inverse_bind.copy()
        ibm[:, :, 3] = [0, 0, 0, 1]  # affine exactly, as glTF requires (a USD round trip rounds)
        ibm = np.ascontiguousarray(ibm.reshape(-1, 16).astype(np.float32))
        s = {"joints": list(skin.joints), "inverseBindMatrices": builder.accessor(ibm, FLOAT, None)}
        if skin.name:
            s["name"] = skin.name
        if skin.skeleton >= 0:
            s["skeleton"] = skin.skeleton
        out.append(s)
    return out


def animations(builder, asset: Asset, weight_node: dict[int, int]) -> list[dict]:
    """Clips; ``weight_node`` maps a model node to the glTF node that holds its morphed mesh."""
    out = []
    inputs: dict[bytes, int] = {}
    for anim in asset.animations:
        samplers, channels = [], []
        for ch in anim.channels:
            times = np.ascontiguousarray(ch.times.astype(np.float32))
            key = times.tobytes()
            if key not in inputs:
                inputs[key] = builder.accessor(times, FLOAT, None, minmax=True)
            values = np.asarray(ch.values, dtype=np.float32)
            if ch.path == "weights":
                values = values.reshape(-1)
            else:
                values = values.reshape(-1, values.shape[-1])
            samplers.append(
                {
                    "input": inputs[key],
                    "output": builder.accessor(np.ascontiguousarray(values), FLOAT, None),
                    "interpolation": ch.interpolation,
                }
            )
            node = weight_node.get(ch.node, ch.node) if ch.path == "weights" else ch.node
            channels.append(
                {"sampler": len(samplers) - 1, "target": {"node": node, "path": ch.path}}
            )
        if channels:
            out.append({"name": anim.name, "samplers": samplers, "channels": channels})
    return out


def cameras(asset: Asset) -> list[dict]:
    """The asset's cameras, their distances in the stage's units: a camera's view space is its
    node's, which the root node's scale (``y_up_meters``) leaves in those units."""
    out = []
    for c in asset.cameras:
        if c.type == "orthographic":
            body = {"xmag": c.xmag, "ymag": c.ymag, "znear": c.znear, "zfar": c.zfar or 100.0}
        else:
            body = {"yfov": c.yfov, "znear": c.znear}
            if c.aspect_ratio:
                body["aspectRatio"] = c.aspect_ratio
            if c.zfar:
                body["zfar"] = c.zfar
        out.append({"name": c.name, "type": c.type, c.type: body})
    return out


def lights(asset: Asset) -> list[dict]:
    """KHR_lights_punctual lights, their range in metres (light properties ignore node scale)."""
    out = []
    for lt in asset.lights:
        d = {"name": lt.name, "type": lt.type, "color": list(lt.color), "intensity": lt.intensity}
        if lt.range is not None and lt.type != "directional":
            d["range"] = lt.range * float(asset.meters_per_unit)
        if lt.type == "spot":
            d["spot"] = {
                "innerConeAngle": lt.inner_cone_angle,
                "outerConeAngle": lt.outer_cone_angle,
            }
        out.append(d)
    return out
