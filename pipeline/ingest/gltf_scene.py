"""The parts of a glTF scene beyond triangles: skins, animations, cameras and punctual lights."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from suture.pipeline.core.model import Animation, Camera, Channel, Light, Skin
from suture.pipeline.ingest.gltf_json import is_int

PATH_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


def read_skins(
    doc: dict, node_map: dict[int, int], accessor: Callable[[int], np.ndarray], fail
) -> list[Skin]:
    """Every skin whose joints are in the scene, joints as model node indices."""
    out = []
    for i, s in enumerate(doc.get("skins", [])):
        joints = s.get("joints")
        if not isinstance(joints, list) or not joints:
            fail(f"skin {i} has no joints")
        for j in joints:
            if j not in node_map:
                fail(f"skin {i} joint {j!r} is not a node of the scene")
        n = len(joints)
        if "inverseBindMatrices" in s:
            ibm = np.asarray(accessor(s["inverseBindMatrices"]), dtype=np.float64)
            if ibm.shape != (n, 16):
                fail(f"skin {i}: inverseBindMatrices must be {n} MAT4, not {ibm.shape}")
            ibm = ibm.reshape(n, 4, 4)  # column-major glTF == row-vector model
        else:
            ibm = np.tile(np.eye(4), (n, 1, 1))
        skel = s.get("skeleton", -1)
        out.append(
            Skin(
                name=s.get("name") or f"skin_{i}",
                joints=[node_map[j] for j in joints],
                inverse_bind=ibm,
                skeleton=node_map.get(skel, -1),
            )
        )
    return out


def read_animations(
    doc: dict,
    node_map: dict[int, int],
    accessor: Callable[[int], np.ndarray],
    morph_counts: dict[int, int],
    fail,
    warnings: list[str],
) -> list[Animation]:
    """Every clip, channels on model nodes; ``morph_counts``: targets of each model node's mesh."""
    out = []
    pointer = elsewhere = 0
    nodes = len(doc.get("nodes", []))
    for a_i, a in enumerate(doc.get("animations", [])):
        anim = Animation(name=a.get("name") or f"animation_{a_i}")
        samplers = a.get("samplers", [])
        skipped = 0
        for c_i, ch in enumerate(a.get("channels", [])):
            what = f"animation {a_i} channel {c_i}"
            target = ch.get("target") or {}
            path = target.get("path")
            if "node" not in target:
                pointer += 1  # KHR_animation_pointer targets
                continue
            if target["node"] not in node_map:
                n = target["node"]
                if not is_int(n) or not 0 <= n < nodes:
                    fail(f"{what} targets a missing node {n!r}")
                elsewhere += 1  # a node of another scene, or of none
                skipped += 1
                continue
            node = node_map[target["node"]]
            s = ch.get("sampler")
            if not isinstance(s, int) or not 0 <= s < len(samplers):
                fail(f"{what} refers to a missing sampler {s!r}")
            smp = samplers[s]
            interp = smp.get("interpolation", "LINEAR")
            if interp not in INTERPOLATIONS:
                fail(f"{what}: unknown interpolation {interp!r}")
            times = np.asarray(accessor(smp["input"]), dtype=np.float64).reshape(-1)
            if len(times) == 0 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
                fail(f"{what}: key times must be finite and strictly increasing")
            values = np.asarray(accessor(smp["output"]), dtype=np.float64)
            if path == "weights":
                width = morph_counts.get(node, 0)
                if width == 0:
                    fail(f"{what} animates weights of a node whose mesh has no morph targets")
                values = values.reshape(-1)
            elif path in PATH_WIDTH:
                width = PATH_WIDTH[path]
            else:
                fail(f"{what}: unknown target path {path!r}")
            per_key = 3 if interp == "CUBICSPLINE" else 1
            if values.size != len(times) * per_key * width:
                fail(
                    f"{what}: {values.size} output values for {len(times)} keys of {path} "
                    f"({interp})"
                )
            values = values.reshape((len(times), 3, width) if per_key == 3 else (len(times), width))
            if path == "rotation" and per_key == 1:  # glTF's are unit quaternions; some files round
                norm = np.linalg.norm(values, axis=1, keepdims=True)
                if np.any(norm == 0):
                    fail(f"{what}: a rotation key is the zero quaternion")
                values = values / norm
            anim.channels.append(Channel(node, path, times, values, interp))
        if anim.channels or not skipped:  # one whose channels all target other scenes goes
            out.append(anim)
    if pointer:
        warnings.append(f"not carried: {pointer} animation channel(s) without a target node")
    if elsewhere:
        warnings.append(
            f"not carried: {elsewhere} animation channel(s) targeting nodes outside the scene"
        )
    return out


def read_camera(doc: dict, index, fail) -> Camera:
    cams = doc.get("cameras", [])
    if not isinstance(index, int) or not 0 <= index < len(cams):
        fail(f"camera {index!r} does not exist")
    c = cams[index]
    kind = c.get("type")
    name = c.get("name") or f"camera_{index}"
    if kind == "perspective":
        p = c.get("perspective") or {}
        return Camera(
            name=name,
            type=kind,
            yfov=float(p.get("yfov", 0.8)),
            aspect_ratio=float(p["aspectRatio"]) if "aspectRatio" in p else None,
            znear=float(p.get("znear", 0.01)),
            zfar=float(p["zfar"]) if "zfar" in p else None,
        )
    if kind == "orthographic":
        o = c.get("orthographic") or {}
        return Camera(
            name=name,
            type=kind,
            xmag=float(o.get("xmag", 1.0)),
            ymag=float(o.get("ymag", 1.0)),
            znear=float(o.get("znear", 0.0)),
            zfar=float(o.get("zfar", 100.0)),
        )
    fail(f"camera {index} has an unknown type {kind!r}")
    raise AssertionError


def read_light(doc: dict, index, fail) -> Light:
    lights = ((doc.get("extensions") or {}).get("KHR_lights_punctual") or {}).get("lights", [])
    if not isinstance(index, int) or not 0 <= index < len(lights):
        fail(f"KHR_lights_punctual light {index!r} does not exist")
    lt = lights[index]
    kind = lt.get("type")
    if kind not in ("point", "spot", "directional"):
        fail(f"light {index} has an unknown type {kind!r}")
    spot = lt.get("spot") or {}
    if len(lt.get("color", [1, 1, 1])) != 3:
        fail(f"light {index} color must be 3 numbers, not {len(lt['color'])}")
    return Light(
        name=lt.get("name") or f"light_{index}",
        type=kind,
        color=tuple(float(x) for x in lt.get("color", [1, 1, 1])),
        intensity=float(lt.get("intensity", 1.0)),
        range=float(lt["range"]) if "range" in lt else None,
        inner_cone_angle=float(spot.get("innerConeAngle", 0.0)),
        outer_cone_angle=float(spot.get("outerConeAngle", np.pi / 4)),
    )
