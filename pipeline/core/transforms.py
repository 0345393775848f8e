"""TRS transforms, quaternions (xyzw, as glTF stores them) and animation curves, in the model's
row-vector convention (a point p maps to p @ M)."""

from __future__ import annotations

import numpy as np


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) xyzw unit quaternions as (..., 3, 3) rotation matrices acting on column vectors."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    r = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - z * w),
            2 * (x * z + y * w),
            2 * (x * y + z * w),
            1 - 2 * (x * x + z * z),
            2 * (y * z - x * w),
            2 * (x * z - y * w),
            2 * (y * z + x * w),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape(r.shape[:-1] + (3, 3))


def compose(t, r, s) -> np.ndarray:
    """(..., 4, 4) row-vector matrices of translation (..., 3), rotation xyzw (..., 4), scale (..., 3)."""
    t, r, s = (np.asarray(a, dtype=np.float64) for a in (t, r, s))
    shape = np.broadcast_shapes(t.shape[:-1], r.shape[:-1], s.shape[:-1])
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = np.swapaxes(quat_matrix(r) * s[..., None, :], -1, -2)
    m[..., 3, :3] = t
    m[..., 3, 3] = 1.0
    return m


def matrix_quat(rot: np.ndarray) -> np.ndarray:
    """xyzw quaternion (w >= 0) of a 3x3 rotation matrix acting on column vectors."""
    m = np.asarray(rot, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def decompose(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(translation, rotation xyzw, scale) of a row-vector matrix without shear."""
    m = np.asarray(matrix, dtype=np.float64)
    cols = m[:3, :3].T  # columns: the scaled local axes
    s = np.linalg.norm(cols, axis=0)
    if np.linalg.det(cols) < 0:
        s[0] = -s[0]
    rot = cols / np.where(s == 0, 1.0, s)[None, :]
    return m[3, :3].copy(), matrix_quat(rot), s


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Row-wise shortest-path spherical interpolation of xyzw quaternions."""
    q0, q1 = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-6
    a = np.where(near, 1 - u, np.sin((1 - u) * theta) / np.where(near, 1, sin))
    b = np.where(near, u, np.sin(u * theta) / np.where(near, 1, sin))
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def sample(
    times: np.ndarray, values: np.ndarray, interpolation: str, at: np.ndarray, rotation: bool
) -> np.ndarray:
    """A glTF sampler evaluated at the times ``at`` (clamped to the keys' range)."""
    times = np.asarray(times, dtype=np.float64)
    at = np.clip(np.asarray(at, dtype=np.float64), times[0], times[-1])
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 1)
    k1 = np.minimum(k + 1, len(times) - 1)
    dt = times[k1] - times[k]
    u = np.where(dt > 0, (at - times[k]) / np.where(dt > 0, dt, 1.0), 0.0)
    if interpolation == "CUBICSPLINE":
        v = np.asarray(values, dtype=np.float64)  # (K, 3, n)
        p0, m0 = v[k, 1], v[k, 2] * dt[:, None]
        p1, m1 = v[k1, 1], v[k1, 0] * dt[:, None]
        u2 = u[:, None]
        out = (
            (2 * u2**3 - 3 * u2**2 + 1) * p0
            + (u2**3 - 2 * u2**2 + u2) * m0
            + (-2 * u2**3 + 3 * u2**2) * p1
            + (u2**3 - u2**2) * m1
        )
        if rotation:
            out /= np.linalg.norm(out, axis=1, keepdims=True)
        return out
    v = np.asarray(values, dtype=np.float64)
    if interpolation == "STEP":
        return v[k].copy()
    if rotation:
        return slerp(v[k], v[k1], u)
    return v[k] + (v[k1] - v[k]) * u[:, None]


def y_up_meters(up_axis: str, meters_per_unit: float) -> np.ndarray | None:
    """The row-vector matrix taking a stage of ``up_axis`` and ``meters_per_unit`` to glTF's frame
    (+Y up, metres): Z up is turned -90 degrees about X (+Z to +Y, +Y to -Z); None when the stage
    is in that frame already."""
    z_up = str(up_axis).upper() == "Z"
    if not z_up and meters_per_unit == 1.0:
        return None
    m = np.eye(4)
    if z_up:
        m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    m[:3, :3] *= float(meters_per_unit)
    return m


def from_y_up(direction, up_axis: str) -> np.ndarray:
    """A direction given in a +Y-up frame (a named view, the default key light) in a stage of
    ``up_axis``: for Z up, +Y becomes +Z and +Z (towards the front) -Y."""
    x, y, z = np.asarray(direction, dtype=np.float64)
    return np.array([x, -z, y]) if str(up_axis).upper() == "Z" else np.array([x, y, z])
