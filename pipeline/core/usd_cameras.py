"""glTF cameras as UsdGeomCamera and KHR_lights_punctual lights as UsdLux, both ways. The glTF
values ride in customData too (``suture:gltfCamera``, ``suture:gltfLight``), so a round trip is
exact; USD's own attributes are what other tools read."""

from __future__ import annotations

import json
import math

from pxr import Gf, Usd, UsdGeom, UsdLux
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


def read_camera(prim: Usd.Prim) -> Camera:
    raw = prim.GetCustomDataByKey("suture:gltfCamera")
    if isinstance(raw, str):
        return Camera(**json.loads(raw))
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
        d = json.loads(raw)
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
