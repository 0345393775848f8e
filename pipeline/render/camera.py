"""Pinhole cameras: from a UsdGeomCamera in the asset, or framed automatically on the scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.errors import OptionError
from suture.pipeline.core.transforms import from_y_up

VIEWS = {
    "front": (0.0, 0.0, 1.0),
    "back": (0.0, 0.0, -1.0),
    "left": (-1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
    "top": (0.0, 1.0, 1e-3),
    "iso": (1.0, 0.8, 1.2),
}


@dataclass
class Camera:
    eye: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    fov: float  # vertical, degrees

    def rays(
        self, x: np.ndarray, y: np.ndarray, width: int, height: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """float32 origins and unit directions through pixel centers (x right, y down)."""
        tan = np.tan(np.radians(self.fov) / 2)
        aspect = width / height
        sx = ((x.astype(np.float64) + 0.5) / width * 2 - 1) * tan * aspect
        sy = (1 - (y.astype(np.float64) + 0.5) / height * 2) * tan
        d = (
            self.forward[None, :]
            + sx[:, None] * self.right[None, :]
            + sy[:, None] * self.up[None, :]
        )
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        o = np.broadcast_to(self.eye.astype(np.float32), d.shape)
        return np.ascontiguousarray(o, dtype=np.float32), np.ascontiguousarray(d, dtype=np.float32)

    def screen_fraction(self, lo: np.ndarray, hi: np.ndarray, width: int, height: int) -> float:
        """Fraction of the image the box [lo, hi] can cover (its projected corners' bounding
        rectangle, clipped to the image): an upper bound on the fraction of pixels that hit it.
        1 when a corner is not in front of the camera."""
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        v = corners - self.eye
        depth = v @ self.forward
        if (depth <= 1e-12).any():
            return 1.0
        tan = np.tan(np.radians(self.fov) / 2)
        sx = (v @ self.right) / (depth * tan * width / height)
        sy = (v @ self.up) / (depth * tan)
        wx = np.clip(sx.max(), -1, 1) - np.clip(sx.min(), -1, 1)
        wy = np.clip(sy.max(), -1, 1) - np.clip(sy.min(), -1, 1)
        return float(wx * wy / 4.0)


def look_at(eye, target, up_hint=(0.0, 1.0, 0.0), fov: float = 35.0) -> Camera:
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up_hint)
    if np.linalg.norm(r) < 1e-9:
        r = np.cross(f, (0.0, 0.0, 1.0))
    r /= np.linalg.norm(r)
    return Camera(eye=eye, forward=f, right=r, up=np.cross(r, f), fov=fov)


def check_view(view: str, owner: str = "view") -> np.ndarray:
    """The unit direction from the scene's center towards the camera of a named view
    (front/back/left/right/top/iso/orbit:DEGREES)."""
    if view.startswith("orbit:"):
        try:
            degrees = float(view[6:])
        except ValueError:
            degrees = float("nan")
        if not np.isfinite(degrees):
            raise OptionError(owner, "view", f"orbit:K takes an angle in degrees, not '{view[6:]}'")
        angle = np.radians(degrees)
        d = np.array([np.sin(angle), 0.6, np.cos(angle)])
    elif view in VIEWS:
        d = np.array(VIEWS[view])
    else:
        raise OptionError(
            owner,
            "view",
            f"is an unknown view '{view}' (front, back, left, right, top, iso, orbit:K)",
        )
    return d / np.linalg.norm(d)


def framed(
    view: str,
    lo: np.ndarray,
    hi: np.ndarray,
    fov: float = 35.0,
    distance: float = 1.0,
    up_axis: str = "Y",
) -> Camera:
    """A camera looking at the bounds' center from ``view`` (front/back/left/right/top/iso/orbit:K),
    upright in a stage of ``up_axis`` (Y or Z)."""
    d = from_y_up(check_view(view), up_axis)
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)
    dist = radius / np.sin(np.radians(fov) / 2) * 1.05 * distance
    return look_at(center + d * dist, center, up_hint=from_y_up((0.0, 1.0, 0.0), up_axis), fov=fov)


def from_usd(stage, time) -> Camera | None:
    """The first UsdGeomCamera of the stage, or None."""
    from pxr import UsdGeom  # deferred: a mesh-file input has no stage, and its render no pxr

    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Camera):
            gf = UsdGeom.Camera(prim).GetCamera(time)
            frustum = gf.frustum
            eye = np.array(frustum.GetPosition())
            rot = frustum.ComputeViewDirection()
            up = np.array(frustum.ComputeUpVector())
            fov = float(gf.GetFieldOfView(gf.FOVVertical))
            return look_at(eye, eye + np.array(rot), up_hint=up, fov=fov)
    return None
