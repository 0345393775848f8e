"""geometry rules: faces, edges, normals, UVs, extents, scale and up axis of every mesh."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt
from suture.pipeline.core.normals import vertex_normals
from suture.pipeline.core.weld import weld
from suture.pipeline.validate.findings import Change, Issue
from suture.pipeline.validate.memo import remembered
from suture.pipeline.validate.registry import rule
from suture.pipeline.validate.rules.usd import up_axis_fix


def _usable(s):
    return [m for m in s.meshes if not m.problem and len(m.counts)]


def _faces(m) -> np.ndarray:
    """The face of each corner."""
    return np.repeat(np.arange(len(m.counts)), m.counts)


def _triangles(m) -> np.ndarray | None:
    """(F, 3) corners' points when every face is a triangle, else None."""
    return m.indices.reshape(-1, 3) if (m.counts == 3).all() else None


def _triangle_areas(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Each triangle's area, 0.5 |(p1 - p0) x (p2 - p0)|, in column arithmetic on contiguous
    coordinate columns gathered one by one (less than half the time of np.cross on gathered
    (F, 3) rows)."""
    xyz = [np.ascontiguousarray(points[:, k]) for k in range(3)]
    corners = [np.ascontiguousarray(tri[:, k]) for k in range(3)]
    a, b = [], []
    for c in xyz:
        c0 = c[corners[0]]
        a.append(c[corners[1]] - c0)
        b.append(c[corners[2]] - c0)
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    return 0.5 * np.sqrt(x * x + y * y + z * z)


def face_areas(m) -> np.ndarray:
    """Each face's area (Newell's vector area, exact for planar polygons)."""
    tri = _triangles(m)
    if tri is not None:
        return _triangle_areas(m.points, tri)
    p = m.points[m.indices]
    cross = np.cross(p, p[m.next_corner()])
    face = _faces(m)
    vec = np.stack([np.bincount(face, cross[:, k], len(m.counts)) for k in range(3)], 1)
    return 0.5 * np.linalg.norm(vec, axis=1)


@rule("geometry/topology", "error",
      "faceVertexCounts, faceVertexIndices and points agree (counts add up, indices in range, "
      "at least 3 corners, finite points)", ("usd",))  # fmt: skip
def topology(s):
    return [Issue(m.problem, m.path) for m in s.meshes if m.problem]


@rule("geometry/degenerate-faces", "warning",
      "faces with a repeated vertex or zero area (degenerate and zero-area triangles)")  # fmt: skip
def degenerate(s):
    out = []
    for m in _usable(s):
        bad, faces, first = remembered("degenerate-faces", m.content, lambda m=m: _degenerate(m))
        if bad:
            out.append(Issue(f"{bad} of {faces} faces are degenerate (faces {first})", m.path))
    return out


def _degenerate(m) -> tuple[int, int, list[int]]:
    """(degenerate faces, faces, the first five degenerate faces)."""
    tri = _triangles(m)
    if tri is not None:
        repeated = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    else:
        a, b = m.indices, m.indices[m.next_corner()]
        repeated = np.bincount(_faces(m), a == b, len(m.counts)) > 0
    size = m.size()
    bad = repeated | (face_areas(m) <= 1e-12 * size * size)
    return int(bad.sum()), len(bad), np.flatnonzero(bad)[:5].tolist()


@rule("geometry/non-manifold-edges", "warning", "edges shared by more than two faces")
def non_manifold(s):
    out = []
    for m in _usable(s):
        many, edges = remembered("non-manifold-edges", m.content, lambda m=m: _non_manifold(m))
        if many:
            out.append(Issue(f"{many} of {edges} edges are shared by more than two faces", m.path))
    return out


def _non_manifold(m) -> tuple[int, int]:
    """(edges shared by more than two faces, edges)."""
    # by position (the model's points may differ in skin data)
    ids = weld(m.points)[1][m.indices].astype(np.int64)
    if _triangles(m) is not None:  # edges 01, 12, 20 of each triangle, one column at a time
        t = ids.reshape(-1, 3)
        ids, nxt = (
            np.concatenate([t[:, 0], t[:, 1], t[:, 2]]),
            np.concatenate([t[:, 1], t[:, 2], t[:, 0]]),
        )
    else:
        nxt = ids[m.next_corner()]
    lo, hi = np.minimum(ids, nxt), np.maximum(ids, nxt)
    key = lo * (int(hi.max(initial=0)) + 1) + hi
    collapsed = lo == hi
    if collapsed.any():
        key = key[~collapsed]
    key.sort()
    # an edge's run in the sorted keys: it starts where the key changes, and a run of more than
    # two starts where the key two further on is still the same
    starts = np.empty(len(key), bool)
    starts[:1] = True
    np.not_equal(key[1:], key[:-1], out=starts[1:])
    many = int(np.count_nonzero(starts[:-2] & (key[2:] == key[:-2])))
    return many, int(np.count_nonzero(starts)) if many else 0


def _normals_fixer(s, findings):
    paths = sorted({f.location for f in findings})
    return [(Change("geometry/normals", p, "primvars:normals recomputed (area-weighted, per vertex)"),
             lambda fix, p=p: recompute_normals(fix.stage.GetPrimAtPath(p))) for p in paths]  # fmt: skip


def recompute_normals(prim) -> None:
    """Area-weighted vertex normals of a mesh as its ``primvars:normals`` (vertex interpolation;
    indices of a weaker layer blocked)."""
    mesh = UsdGeom.Mesh(prim)
    vn = vertex_normals(
        mesh.GetPointsAttr().Get(),
        mesh.GetFaceVertexCountsAttr().Get(),
        mesh.GetFaceVertexIndicesAttr().Get(),
        mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded,
    )
    pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
        "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.vertex
    )
    pv.Set(Vt.Vec3fArray.FromNumpy(vn.astype(np.float32)))
    pv.BlockIndices()


@rule("geometry/normals", "error", "normals that are NaN, infinite or not of unit length",
      fixer=_normals_fixer)  # fmt: skip
def normals(s):
    tol = s.options.value("normal-tolerance")
    out = []
    for m in s.meshes:
        if m.normals is None or not len(m.normals):
            continue
        finite = np.isfinite(m.normals).all(axis=1)
        length = np.linalg.norm(np.where(finite[:, None], m.normals, 0.0), axis=1)
        off = finite & (np.abs(length - 1.0) > tol)
        if (~finite).any():
            out.append(
                Issue(
                    f"{int((~finite).sum())} of {len(finite)} normals are NaN or infinite", m.path
                )
            )
        if off.any():
            worst = float(length[off][np.argmax(np.abs(length[off] - 1))])
            out.append(Issue(f"{int(off.sum())} of {len(finite)} normals are not of unit length "
                             f"(one has length {worst:.4g})", m.path))  # fmt: skip
    return out


@rule("geometry/uvs", "error", "UV values that are NaN or infinite")
def uvs(s):
    out = []
    for m in s.meshes:
        for name, v in sorted(m.uvs.items()):
            bad = ~np.isfinite(v).all(axis=1) if len(v) else np.zeros(0, bool)
            if bad.any():
                out.append(
                    Issue(
                        f"UV set {name}: {int(bad.sum())} of {len(v)} values are NaN or infinite",
                        m.path,
                    )
                )
    return out


def _extent_fixer(s, findings):
    paths = sorted({f.location for f in findings})
    return [(Change("geometry/extent", p, "extent computed from the points"),
             lambda fix, p=p: compute_extent(fix.stage.GetPrimAtPath(p))) for p in paths]  # fmt: skip


def compute_extent(prim) -> None:
    """The mesh's extent from its points, at its default and at every time sample of the points."""
    mesh = UsdGeom.Mesh(prim)
    attr = mesh.GetExtentAttr()
    for t in [Usd.TimeCode.Default(), *map(Usd.TimeCode, mesh.GetPointsAttr().GetTimeSamples())]:
        ext = UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, t)
        if ext is not None:
            attr.Set(ext, t)


@rule("geometry/extent", "error", "each mesh's extent is authored and bounds its points",
      ("usd",), fixer=_extent_fixer)  # fmt: skip
def extent(s):
    out = []
    for m in _usable(s):
        if m.extent is None:
            out.append(Issue("no extent authored", m.path, "missing", "warning"))
            continue
        lo, hi = m.bounds
        slack = 1e-6 * max(m.size(), 1e-12)
        if (
            m.extent.shape != (2, 3)
            or (m.extent[0] > lo + slack).any()
            or (m.extent[1] < hi - slack).any()
        ):
            out.append(Issue(f"extent {m.extent.round(6).tolist()} does not bound the points "
                             f"({lo.round(6).tolist()} .. {hi.round(6).tolist()})", m.path, "stale"))  # fmt: skip
    return out


@rule("geometry/scale", "warning",
      "the asset's size in metres (its declared metersPerUnit) is plausible: a 2 km chair is not",
      ("usd", "gltf"))  # fmt: skip
def scale(s):
    mpu = s.meters_per_unit()
    meshes = [m for m in _usable(s) if len(m.points)]
    if mpu is None or not meshes:
        return []
    bounds = [m.world_bounds() for m in meshes]
    lo3, hi3 = np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)
    side = float((hi3 - lo3).max()) * mpu
    lo, hi = s.options.value("scale-min-m"), s.options.value("scale-max-m")
    if lo <= side <= hi:
        return []
    return [Issue(f"its largest side is {side:.4g} m (metersPerUnit {mpu:g}); plausible is "
                  f"{lo:g} m to {hi:g} m", "/")]  # fmt: skip


def _up_axis_fixer(s, findings):
    return [up_axis_fix("geometry/up-axis", s.options.up_axis)] if s.options.up_axis else []


@rule("geometry/up-axis", "warning", "the stage declares its up axis (upAxis)", ("usd",),
      fixer=_up_axis_fixer)  # fmt: skip
def up_axis(s):
    if s.stage.HasAuthoredMetadata("upAxis"):
        return []
    return [Issue("no upAxis declared (readers assume Y)", "/")]
