"""The meshes the geometry rules look at, as polygons: read from a USD stage as authored (so a
broken mesh is still looked at, and a missing texture does not stop it), or from the asset model
of the other formats."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from pxr import Sdf, Usd, UsdGeom
from suture.pipeline.core.arrays import column_bounds
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.model import Asset
from suture.pipeline.validate.memo import digest

UV_TYPES = (
    Sdf.ValueTypeNames.TexCoord2fArray,
    Sdf.ValueTypeNames.TexCoord2dArray,
    Sdf.ValueTypeNames.TexCoord2hArray,
    Sdf.ValueTypeNames.Float2Array,
)


@dataclass
class MeshView:
    path: str
    points: np.ndarray  # (V, 3) float64, the mesh's own space
    counts: np.ndarray  # corners per face
    indices: np.ndarray  # point of each corner
    world: np.ndarray = field(default_factory=lambda: np.eye(4))  # local to world (row vectors)
    normals: np.ndarray | None = None  # the normal values, any interpolation
    uvs: dict[str, np.ndarray] = field(default_factory=dict)  # UV set -> its values
    extent: np.ndarray | None = None  # (2, 3) as authored (USD only)
    problem: str = ""  # why the faces cannot be used ("" when they can)

    @cached_property
    def content(self) -> bytes:
        """The digest of its points and faces (``memo``): a mesh of another input with the same
        arrays shares the rules' results."""
        return digest(self.points, self.counts, self.indices)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) of the points (computed once: the rules share it)."""
        return column_bounds(self.points)

    def size(self) -> float:
        """The longest side of the points' bounding box."""
        lo, hi = self.bounds
        return float((hi - lo).max()) if len(self.points) else 0.0

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) of the points in world space."""
        if np.array_equal(self.world, np.eye(4)):
            return self.bounds
        p = self.world_points()
        return column_bounds(p)

    def world_points(self) -> np.ndarray:
        w = self.world
        if np.array_equal(w, np.eye(4)):
            return self.points
        if np.array_equal(w[:, 3], [0.0, 0.0, 0.0, 1.0]):  # affine: no homogeneous divide
            p = self.points  # column arithmetic, not a BLAS call (its threads spin under load)
            return p[:, :1] * w[0, :3] + p[:, 1:2] * w[1, :3] + p[:, 2:3] * w[2, :3] + w[3, :3]
        h = np.c_[self.points, np.ones(len(self.points))] @ self.world
        return h[:, :3] / h[:, 3:]

    def next_corner(self) -> np.ndarray:
        """The next corner of each corner's face."""
        starts = np.cumsum(self.counts) - self.counts
        face = np.repeat(np.arange(len(self.counts)), self.counts)
        pos = np.arange(len(self.indices)) - starts[face]
        return starts[face] + (pos + 1) % self.counts[face]


def _array(value, dtype, columns: int = 0) -> np.ndarray:
    a = np.asarray(value if value is not None else [], dtype=dtype)
    return a.reshape(-1, columns) if columns else a.reshape(-1)


def _value(attr):
    """An attribute's default value, else its earliest time sample."""
    if not attr:
        return None
    v = attr.Get()
    return (
        v
        if v is not None or not attr.GetNumTimeSamples()
        else attr.Get(Usd.TimeCode.EarliestTime())
    )


def _read(attr, dtype, columns: int = 0) -> tuple[np.ndarray, str]:
    """An attribute's value as an array, or an empty one and why it cannot be used (a value of an
    unknown type such as ``point1f[]``, or of another shape than the schema's)."""
    value = _value(attr)
    try:
        return _array(value, dtype, columns), ""
    except (TypeError, ValueError):
        stack = attr.GetPropertyStack(Usd.TimeCode.Default())
        written = str(stack[0].typeName) if stack else str(attr.GetTypeName())
        why = f"{attr.GetName()} holds no usable value (declared '{written}')"
        return _array(None, dtype, columns), why


def _topology_problem(points, counts, indices) -> str:
    if int(counts.sum()) != len(indices):
        return f"faceVertexCounts add up to {int(counts.sum())} corners but faceVertexIndices has {len(indices)}"
    if len(indices) and (indices.min() < 0 or indices.max() >= len(points)):
        return f"faceVertexIndices reach outside the {len(points)} points"
    if (counts < 3).any():
        return f"{int((counts < 3).sum())} faces have fewer than 3 corners"
    if not np.isfinite(points).all():
        return f"{int((~np.isfinite(points)).any(axis=1).sum())} points are NaN or infinite"
    return ""


def usd_meshes(stage: Usd.Stage) -> list[MeshView]:
    """Every visible, non-guide mesh of the stage (guides are cage rigs)."""
    cache = UsdGeom.XformCache()
    out = []
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        if not prim.IsA(UsdGeom.Mesh) or UsdGeom.Imageable(prim).ComputePurpose() == "guide":
            continue
        try:
            out.append(_usd_mesh(prim, cache))
        except (TypeError, ValueError) as e:  # a value of an unregistered type or ragged shape
            raise InputError(
                f"mesh {prim.GetPath()}: malformed attribute value ({e})",
                stage.GetRootLayer().realPath or None,
            ) from None
    return out


def _usd_mesh(prim: Usd.Prim, cache: UsdGeom.XformCache) -> MeshView:
    """One mesh as authored; an attribute that holds no usable value makes its ``problem``."""
    mesh = UsdGeom.Mesh(prim)
    points, bad_points = _read(mesh.GetPointsAttr(), np.float64, 3)
    counts, bad_counts = _read(mesh.GetFaceVertexCountsAttr(), np.int64)
    indices, bad_indices = _read(mesh.GetFaceVertexIndicesAttr(), np.int64)
    api = UsdGeom.PrimvarsAPI(prim)
    pv = api.GetPrimvar("normals")
    attr = pv.GetAttr() if pv and pv.HasValue() else mesh.GetNormalsAttr()
    normals, bad_normals = _read(attr, np.float64, 3) if _value(attr) is not None else (None, "")
    uvs = {
        str(p.GetPrimvarName()): _array(p.Get(), np.float64, 2)
        for p in api.GetPrimvarsWithValues()
        if p.GetTypeName() in UV_TYPES and not p.GetPrimvarName().startswith("suture:")
    }
    extent, bad_extent = _read(mesh.GetExtentAttr(), np.float64, 3)
    authored_extent = _value(mesh.GetExtentAttr()) is not None and not bad_extent
    unusable = bad_points or bad_counts or bad_indices or bad_normals or bad_extent
    return MeshView(
        path=str(prim.GetPath()), points=points, counts=counts, indices=indices,
        world=np.array(cache.GetLocalToWorldTransform(prim)), normals=normals, uvs=uvs,
        extent=extent if authored_extent else None,
        problem=unusable or _topology_problem(points, counts, indices),
    )  # fmt: skip


def asset_meshes(asset: Asset) -> list[MeshView]:
    """The meshes of an asset read from glTF, OBJ, PLY, STL or OFF (triangles)."""
    return [
        MeshView(
            path=m.path or m.name,
            points=np.asarray(m.points, np.float64),
            counts=np.full(len(m.triangles), 3, np.int64),
            indices=np.asarray(m.triangles, np.int64).reshape(-1),
            world=asset.world_matrix(m.node) if m.node >= 0 else np.eye(4),
            normals=None if m.normals is None else np.asarray(m.normals.values, np.float64),
            uvs={k: np.asarray(v.values, np.float64) for k, v in m.uv_sets.items()},
        )  # fmt: skip
        for m in asset.meshes
    ]
