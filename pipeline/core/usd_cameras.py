"""glTF cameras as UsdGeomCamera and KHR_lights_punctual lights as UsdLux, both ways. The glTF
values ride in customData too (``suture:gltfCamera``, ``suture:gltfLight``), so a round trip is
exact; USD's own attributes are what other tools read."""

from __future__ import annotations

import json
import math

from pxr import Gf, Usd, UsdGeom, UsdLux
from suture.pipeline.core.custom_data import custom_json
from suture.pipeline.core.model import Camera, Light

FOCAL = 50.0  # focal length written for perspective cameras; the apertures give the field of view
INFINITE_FAR = 1e6
ORTHO_UNIT = 0.1  # USD orthographic apertures are in tenths of a scene unit


def write_camera(stage: Usd.Stage, path, cam: Camera) -> UsdGeom.Camera:
    c = UsdGeom.Camera.Define(stage, path)
    if cam.type == "orthographic":
        c.CreateProjectionAttr(UsdGeom.Tokens.orthographic)
        c.CreateHorizontalApertureAttr(2 * cam.xmag / ORTHO_UNIT)
        c.CreateVerticalApertureAttr(2 * cam.ymag / ORTHO_UNIT)
    else:
        c.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        c.CreateFocalLengthAttr(FOCAL)
        vertical = 2 * FOCAL * math.tan(cam.yfov / 2)
        c.CreateVerticalApertureAttr(vertical)
        c.CreateHorizontalApertureAttr(vertical * (cam.aspect_ratio or 1.0))
    c.CreateClippingRangeAttr(Gf.Vec2f(cam.znear, cam.zfar if cam.zfar else INFINITE_FAR))
    body = {k: v for k, v in vars(cam).items()}
    c.GetPrim().SetCustomDataByKey("suture:gltfCamera", json.dumps(body, sort_keys=True))
    return c


_NUMBER = (int, float)
# the fields of each record: the types its values may have, and the words that say so
_CAMERA = {"name": ((str,), "a string"), "type": (("perspective", "orthographic"), "perspective or orthographic"),
           "yfov": (_NUMBER, "a number"), "aspect_ratio": ((*_NUMBER, None), "a number or null"),
           "xmag": (_NUMBER, "a number"), "ymag": (_NUMBER, "a number"), "znear": (_NUMBER, "a number"),
           "zfar": ((*_NUMBER, None), "a number or null")}  # fmt: skip
_LIGHT = {"name": ((str,), "a string"), "type": (("point", "spot", "directional"), "point, spot or directional"),
          "color": ("rgb", "3 numbers"), "intensity": (_NUMBER, "a number"),
          "range": ((*_NUMBER, None), "a number or null"), "inner_cone_angle": (_NUMBER, "a number"),
          "outer_cone_angle": (_NUMBER, "a number")}  # fmt: skip


def _fits(value, kinds) -> bool:
    if kinds == "rgb":
        return isinstance(value, list) and len(value) == 3 and all(_fits(x, _NUMBER) for x in value)
    if isinstance(value, bool) or (isinstance(value, float) and not math.isfinite(value)):
        return False
    if isinstance(value, str) and all(isinstance(k, str) for k in kinds):  # one of these words
        return value in kinds
    return any(
        value is None if k is None else isinstance(k, type) and isinstance(value, k) for k in kinds
    )


def _record(prim: Usd.Prim, key: str, fields: dict) -> dict:
    """The JSON object a prim's customData ``key`` holds, each field of the types ``fields`` gives
    (ValueError naming the prim and the field otherwise: the reader's malformed-data error)."""
    where = f"{prim.GetPath()} customData {key}"
    d = custom_json(prim, key)
    if d is None:  # JSON null
        raise ValueError(f"{where} is not a JSON object")
    for name, value in d.items():
        if name not in fields:
            raise ValueError(f"{where} has an unknown field {name!r}")
        kinds, words = fields[name]
        if not _fits(value, kinds):
            raise ValueError(f"{where}: {name} must be {words}, not {json.dumps(value)[:40]}")
    return d


def read_camera(prim: Usd.Prim) -> Camera:
    raw = prim.GetCustomDataByKey("suture:gltfCamera")
    if isinstance(raw, str):
        return Camera(**_record(prim, "suture:gltfCamera", _CAMERA))
    c = UsdGeom.Camera(prim)
    near, far = c.GetClippingRangeAttr().Get() or (1.0, INFINITE_FAR)
    far = None if far >= INFINITE_FAR else float(far)
    h = float(c.GetHorizontalApertureAttr().Get())
    v = float(c.GetVerticalApertureAttr().Get())
    if c.GetProjectionAttr().Get() == UsdGeom.Tokens.orthographic:
        return Camera(
            prim.GetName(),
            "orthographic",
            xmag=h * ORTHO_UNIT / 2,
            ymag=v * ORTHO_UNIT / 2,
            znear=float(near),
            zfar=far or INFINITE_FAR,
        )
    focal = float(c.GetFocalLengthAttr().Get())
    return Camera(
        prim.GetName(),
        "perspective",
        yfov=2 * math.atan(v / (2 * focal)),
        aspect_ratio=h / v,
        znear=float(near),
        zfar=far,
    )


def write_light(stage: Usd.Stage, path, light: Light) -> Usd.Prim:
    if light.type == "directional":
        lt = UsdLux.DistantLight.Define(stage, path)
    else:
        lt = UsdLux.SphereLight.Define(stage, path)
        lt.CreateRadiusAttr(0.0)
        lt.CreateTreatAsPointAttr(True)
        if light.type == "spot":
            shaping = UsdLux.ShapingAPI.Apply(lt.GetPrim())
            outer = light.outer_cone_angle
            shaping.CreateShapingConeAngleAttr(math.degrees(outer))
            soft = (outer - light.inner_cone_angle) / outer if outer > 0 else 0.0
            shaping.CreateShapingConeSoftnessAttr(max(0.0, min(1.0, soft)))
    lt.CreateIntensityAttr(light.intensity)
    lt.CreateColorAttr(Gf.Vec3f(*light.color))
    prim = lt.GetPrim()
    prim.SetCustomDataByKey("suture:gltfLight", json.dumps(vars(light), sort_keys=True))
    return prim


def read_light(prim: Usd.Prim) -> Light | None:
    raw = prim.GetCustomDataByKey("suture:gltfLight")
    if isinstance(raw, str):
        d = _record(prim, "suture:gltfLight", _LIGHT)
        if "color" in d:
            d["color"] = tuple(d["color"])
        return Light(**d)
    if prim.IsA(UsdLux.DistantLight):
        kind = "directional"
    elif prim.IsA(UsdLux.SphereLight):
        kind = "spot" if prim.HasAPI(UsdLux.ShapingAPI) else "point"
    else:
        return None
    api = UsdLux.LightAPI(prim)
    light = Light(
        prim.GetName(),
        kind,
        color=tuple(float(x) for x in api.GetColorAttr().Get()),
        intensity=float(api.GetIntensityAttr().Get()),
    )
    if kind == "spot":
        shaping = UsdLux.ShapingAPI(prim)
        outer = math.radians(float(shaping.GetShapingConeAngleAttr().Get()))
        soft = float(shaping.GetShapingConeSoftnessAttr().Get() or 0.0)
        light.outer_cone_angle = min(outer, math.pi / 2)
        light.inner_cone_angle = light.outer_cone_angle * (1 - soft)
    return light
