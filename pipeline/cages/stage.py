"""The cage stage on an asset folder: ``cage.usdc`` (rig + bindings), ``deform.usdc``, ``influence.usda``."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt
from scipy.sparse import csr_matrix
from suture.pipeline import ingest
from suture.pipeline.cages.coords import ScaledNormals
from suture.pipeline.cages.rig import COORDS, Binding, Rig
from suture.pipeline.core.errors import InputError, OptionError, UsageError
from suture.pipeline.core.layers import open_without, root_layer_path, write_stage_layer
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.results import Result
from suture.pipeline.core.usd_instances import mesh_prims
from suture.pipeline.core.usd_read import open_stage
from suture.pipeline.core.usd_write import VERTEX_COLORS, prim_name

BIND_LAYER, DEFORM_LAYER, INFLUENCE_LAYER = "cage.usdc", "deform.usdc", "influence.usda"
USD_FORMATS = (".usda", ".usdc", ".usd", ".usdz")


def read_description(path: Path | None) -> dict:
    """The per-cage description file: {"cages": {name: {"coords": "gc", "h": 0.4}}}."""
    if path is None:
        return {}
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as e:
        raise InputError(f"cannot read file ({e.strerror})", path) from None
    except json.JSONDecodeError as e:
        raise InputError(f"malformed JSON: {e.msg} at line {e.lineno}", path) from None
    cages = doc.get("cages") if isinstance(doc, dict) else None
    if not isinstance(cages, dict):
        raise InputError("expected an object with a 'cages' object", path)
    wrong = description_problem(cages)
    if wrong is not None:
        raise InputError(wrong, path)
    return cages


def _h(x) -> bool:
    """A boundary weight parameter: a number in (0, 1] (Eq. 20)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and 0 < x <= 1


def description_problem(cages: Mapping) -> str | None:
    """What is wrong with per-cage settings ({name: {"coords", "h", "parent", "borders"}}), or
    None."""
    for name, opts in cages.items():
        if not isinstance(opts, Mapping) or set(opts) - {"coords", "h", "parent", "borders"}:
            return f"cage {name}: settings are coords, h, parent and borders"
        borders = opts.get("borders", {})
        if not isinstance(borders, Mapping) or not all(map(_h, borders.values())):
            return f"cage {name}: borders maps adjacent cage names to h values in (0, 1]"
        if "h" in opts and not _h(opts["h"]):
            return f"cage {name}: h must be a number in (0, 1], not {_shown(opts['h'])}"
        if "parent" in opts and not isinstance(opts["parent"], str):
            return f"cage {name}: parent must be a cage's name, not {_shown(opts['parent'])}"
        if "coords" in opts and opts["coords"] not in COORDS:
            return f"cage {name}: unknown coords '{opts['coords']}'"
    return None


def _shown(value) -> str:
    try:
        return json.dumps(value)[:40]
    except (TypeError, ValueError):
        return repr(value)[:40]


@dataclass(frozen=True)
class BindOptions:
    coords: str = "mvc"  # of cages (and join cages) without their own setting
    per_cage: Mapping | Path | None = (
        None  # {name: {"coords", "h", "parent", "borders"}} or its JSON file
    )
    h: float = 0.6  # boundary weight parameter of Eq. 20
    distance: str = "auto"  # coordinates for Omega's distances (Eq. 16): auto, mvc or hc
    force: bool = False
    read: ReadOptions = ReadOptions()  # how the asset and the cages file are read

    def __post_init__(self) -> None:
        if self.coords not in COORDS:
            raise OptionError(
                "BindOptions", "coords", f"must be one of {', '.join(COORDS)}, not '{self.coords}'"
            )
        if not 0 < self.h <= 1:
            raise OptionError("BindOptions", "h", f"must lie in (0, 1], not {self.h}")
        if self.distance not in ("auto", "mvc", "hc"):
            raise OptionError(
                "BindOptions", "distance", f"must be auto, mvc or hc, not '{self.distance}'"
            )
        if isinstance(self.per_cage, Mapping):
            wrong = description_problem(self.per_cage)
            if wrong is not None:
                raise OptionError("BindOptions", "per_cage", f"is wrong: {wrong}")

    def cage_settings(self) -> dict:
        """Every described cage's settings, with the default h filled in."""
        per = (
            read_description(self.per_cage)
            if isinstance(self.per_cage, Path)
            else dict(self.per_cage or {})
        )
        return {name: {"h": self.h, **opts} for name, opts in per.items()}


@dataclass(frozen=True)
class CageInfo:
    name: str
    coords: str
    h: float
    vertices: int
    neighbours: tuple[str, ...]


@dataclass(frozen=True)
class BoundMesh:
    mesh: str
    points: int
    weights: int  # stored non-zeros


@dataclass(frozen=True)
class BindResult(Result):
    layer: Path
    cages: tuple[CageInfo, ...]
    meshes: tuple[BoundMesh, ...]


def _mesh_points(stage, time=None):
    """(prim, world points, local-to-world matrix) of every mesh of the composed asset; an instanced
    mesh once, as its prototype prim placed where its first instance is (its binding and
    deformation reach every instance)."""
    t = Usd.TimeCode.Default() if time is None else time
    out = []
    for prim, placed in mesh_prims(stage):
        if not prim.GetPath().HasPrefix(_rig_path(stage)):
            pts = np.asarray(UsdGeom.Mesh(placed).GetPointsAttr().Get(t), dtype=np.float64)
            m = np.array(UsdGeom.Xformable(placed).ComputeLocalToWorldTransform(t))
            out.append((prim, (np.c_[pts, np.ones(len(pts))] @ m)[:, :3], m))
    return out


def _rig_path(stage):
    return stage.GetDefaultPrim().GetPath().AppendChild("Rig")


def bind_asset(
    asset_dir: Path, cages_file: Path, options: BindOptions = BindOptions(), progress=None
) -> BindResult:
    """Binds every mesh of the asset to the rig in ``cages_file``; writes ``cage.usdc``;
    ``progress(i, n, label)`` is called before each cage of each mesh."""
    root = root_layer_path(asset_dir)
    settings = options.cage_settings()
    try:
        rig = Rig.load(cages_file, options.coords, settings, options.distance, options.read)
    except UsageError as e:  # settings the per-cage file gave: name it
        if e.path is None and isinstance(options.per_cage, Path):
            raise InputError(e.problem, options.per_cage) from None
        raise
    for c in rig.all_cages:
        if c.name not in settings:
            c.h = options.h
    # Bind the rest pose: the asset without an earlier binding or deformation.
    stage = open_without(root.parent, [BIND_LAYER, DEFORM_LAYER, INFLUENCE_LAYER], options.read)
    meshes = _mesh_points(stage)
    if not meshes:
        raise InputError("no meshes to bind (points and lines are not)", root)
    bindings = []
    for k, (prim, pts, _) in enumerate(meshes):
        try:
            bindings.append(rig.bind(pts, _per_mesh(progress, k, len(meshes), prim.GetName())))
        except InputError as e:
            raise InputError(f"mesh {prim.GetPath()}: {e.problem}", cages_file) from None

    def author(st) -> None:
        cage_paths = _author_rig(st, rig)
        for (prim, _, _), bd in zip(meshes, bindings, strict=True):
            _author_binding(st.GetPrimAtPath(prim.GetPath()), bd, rig, cage_paths)

    layer = write_stage_layer(root.parent, BIND_LAYER, author, force=options.force)
    return BindResult(
        layer=layer,
        cages=tuple(
            CageInfo(
                c.name,
                c.coords,
                c.h,
                int(len(c.vertices)),
                tuple(rig.cages[j].name for j in rig.adjacent[i]),
            )
            for i, c in enumerate(rig.cages)
        ),
        meshes=tuple(
            BoundMesh(str(prim.GetPath()), int(bd.A.shape[0]), int(bd.A.nnz + bd.B.nnz))
            for (prim, _, _), bd in zip(meshes, bindings, strict=True)
        ),
    )


def _per_mesh(progress, k: int, count: int, mesh: str):
    """Mesh ``k`` of ``count``'s share of a per-cage ``progress`` callback."""
    if progress is None:
        return None
    return lambda i, n, cage: progress(k * n + i, count * n, f"{mesh}: cage {cage}")


def _author_rig(st, rig: Rig) -> list:
    """The cage prims (guide purpose, ``SutureCageAPI``) under the root's Rig scope; returns the
    top-level cages' paths."""
    rig_path = _rig_path(st)
    UsdGeom.Scope.Define(st, rig_path)
    taken: set[str] = set()
    cage_paths = []
    path_of = {}
    for c in rig.all_cages:
        ids = c.points  # the cage file's point order, so a pose file's points match it
        local = np.empty(len(rig.vertices), dtype=np.int32)
        local[ids] = np.arange(len(ids), dtype=np.int32)
        m = UsdGeom.Mesh.Define(st, rig_path.AppendChild(prim_name(c.name, taken)))
        m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(rig.vertices[ids].astype(np.float32)))
        m.CreateFaceVertexCountsAttr([3] * len(c.faces))
        m.CreateFaceVertexIndicesAttr(
            Vt.IntArray.FromNumpy(np.ascontiguousarray(local[c.faces].ravel()))
        )
        m.CreateSubdivisionSchemeAttr("none")
        m.CreatePurposeAttr(UsdGeom.Tokens.guide)
        p = m.GetPrim()
        p.ApplyAPI("SutureCageAPI")
        p.GetAttribute("suture:cage:coords").Set(c.coords)
        p.GetAttribute("suture:cage:h").Set(float(c.h))
        p.GetAttribute("suture:cage:level").Set(int(c.level))
        if c.borders:
            names = sorted(c.borders)
            p.GetAttribute("suture:cage:borderCages").Set(names)
            p.GetAttribute("suture:cage:borderH").Set([float(c.borders[n]) for n in names])
        p.GetAttribute("suture:cage:rigVertex").Set(Vt.IntArray.FromNumpy(ids.astype(np.int32)))
        p.SetCustomDataByKey("suture:cageName", c.name)
        path_of[c.name] = p.GetPath()
        if c.level == 0:
            cage_paths.append(p.GetPath())
    for c in rig.all_cages:
        if c.parent is not None:
            st.GetPrimAtPath(path_of[c.name]).GetRelationship("suture:cage:parent").SetTargets(
                [path_of[c.parent]]
            )
    return cage_paths


def _author_binding(p, bd: Binding, rig: Rig, cage_paths: list) -> None:
    """A mesh's ``SutureCageBindingAPI``: S's sparse weights, the faces and rest vertices, b."""
    p.ApplyAPI("SutureCageBindingAPI")
    p.GetRelationship("suture:cage:rig").SetTargets(cage_paths)
    for name, mat in (("vertexWeights", bd.A), ("faceWeights", bd.B)):
        p.GetAttribute(f"suture:cage:{name}:indptr").Set(
            Vt.IntArray.FromNumpy(mat.indptr.astype(np.int32))
        )
        p.GetAttribute(f"suture:cage:{name}:indices").Set(
            Vt.IntArray.FromNumpy(mat.indices.astype(np.int32))
        )
        p.GetAttribute(f"suture:cage:{name}:values").Set(
            Vt.DoubleArray.FromNumpy(mat.data.astype(np.float64))
        )
    p.GetAttribute("suture:cage:faces").Set(
        Vt.IntArray.FromNumpy(bd.faces.astype(np.int32).ravel())
    )
    p.GetAttribute("suture:cage:restVertices").Set(Vt.Vec3dArray.FromNumpy(rig.vertices))
    p.GetAttribute("suture:cage:boundaryWeight").Set(
        Vt.FloatArray.FromNumpy(bd.b.astype(np.float32))
    )


def load_bindings(stage) -> tuple[dict[str, np.ndarray], list]:
    """(rig vertex ids of each cage by name, [(mesh prim, A, B, faces, rest vertices, b)]) stored in
    the asset."""
    cages = {}
    for prim in stage.Traverse():
        if "SutureCageAPI" in prim.GetAppliedSchemas():
            name = prim.GetCustomDataByKey("suture:cageName") or prim.GetName()
            cages[name] = np.asarray(
                prim.GetAttribute("suture:cage:rigVertex").Get(), dtype=np.int64
            )
    out = []
    for prim, _ in mesh_prims(stage):
        if "SutureCageBindingAPI" not in prim.GetAppliedSchemas():
            continue
        rest = np.asarray(prim.GetAttribute("suture:cage:restVertices").Get(), dtype=np.float64)
        faces = np.asarray(prim.GetAttribute("suture:cage:faces").Get(), dtype=np.int64).reshape(
            -1, 3
        )
        out.append((prim, _csr(prim, "vertexWeights", len(rest)), _csr(prim, "faceWeights", len(faces)), faces, rest,
                    np.asarray(prim.GetAttribute("suture:cage:boundaryWeight").Get(), dtype=np.float64)))  # fmt: skip
    if not cages or not out:
        raise UsageError("the asset has no cage binding (run suture cage bind first)")
    return cages, out


def _csr(prim, name: str, cols: int) -> csr_matrix:
    def get(k):
        return np.asarray(prim.GetAttribute(f"suture:cage:{name}:{k}").Get())

    indptr = get("indptr").astype(np.int64)
    return csr_matrix(
        (get("values").astype(np.float64), get("indices").astype(np.int64), indptr),
        shape=(len(indptr) - 1, cols),
    )


def _deformed(A, B, faces, rest, v):
    out = A @ v
    if len(faces):
        out = out + B @ ScaledNormals(rest, faces)(v)
    return out


@dataclass(frozen=True)
class DeformOptions:
    layer: str = DEFORM_LAYER  # the layer's file name in the asset folder
    force: bool = False
    read: ReadOptions = ReadOptions()  # how the asset and the pose file are read

    def __post_init__(self) -> None:
        if "/" in self.layer or not self.layer.endswith((".usda", ".usdc")):
            raise OptionError(
                "DeformOptions",
                "layer",
                f"takes a layer file name ending in .usda or .usdc, not '{self.layer}'",
            )


@dataclass(frozen=True)
class DeformResult(Result):
    layer: Path
    time_samples: tuple[float, ...]
    cages_posed: tuple[str, ...]
    ignored: tuple[str, ...]  # pose meshes that name no cage
    unposed: tuple[str, ...]  # cages the pose has no mesh for: they keep their rest shape
    meshes: tuple[str, ...]


def _world_points(prim, code) -> np.ndarray:
    pts = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(code), dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(code))
    return (np.c_[pts, np.ones(len(pts))] @ m)[:, :3]


def _checked(name: str, pts: np.ndarray, expected: int, pose_file: Path) -> np.ndarray:
    if len(pts) != expected:
        raise InputError(
            f"cage {name}: {len(pts)} posed points for {expected} cage points", pose_file
        )
    if not np.all(np.isfinite(pts)):
        raise InputError(f"cage {name}: NaN/Inf posed points", pose_file)
    return pts


class _Pose:
    """The posed cage meshes of a pose file, by name: a USD file (time-sampled or not) or any mesh
    file ``ingest`` reads (one pose)."""

    def __init__(self, pose_file: Path, read: ReadOptions) -> None:
        self.prims: dict[str, Usd.Prim] = {}
        self.static: dict[str, np.ndarray] = {}
        self.stage = None  # kept open while its prims are read
        if pose_file.suffix.lower() in USD_FORMATS:
            self.stage = open_stage(pose_file, None, read)
            for prim in self.stage.Traverse():
                if prim.IsA(UsdGeom.Mesh):
                    self.prims.setdefault(prim.GetName(), prim)
        else:
            asset = ingest.load(pose_file, read)
            for m in asset.meshes:
                w = asset.world_matrix(m.node) if m.node >= 0 else np.eye(4)
                pts = (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
                self.static.setdefault(m.name, pts)
        self.names = list(self.prims) or list(self.static)

    def __contains__(self, name: str) -> bool:
        return name in self.prims or name in self.static

    def times(self, names: list[str]) -> list[float]:
        samples = (UsdGeom.Mesh(self.prims[n]).GetPointsAttr().GetTimeSamples() for n in names)
        return sorted({t for ts in samples for t in ts}) if self.prims else []

    def points(self, name: str, code) -> np.ndarray:
        return _world_points(self.prims[name], code) if self.prims else self.static[name]


def deform_asset(
    asset_dir: Path, pose_file: Path, options: DeformOptions = DeformOptions()
) -> DeformResult:
    """Writes the meshes' deformed points (time samples when the pose has them) into the deform layer."""
    root = root_layer_path(asset_dir)
    stage = open_stage(root, None, options.read)
    cages, bindings = load_bindings(stage)
    pose_file = Path(pose_file)
    posed_prims = _Pose(pose_file, options.read)
    matched = [n for n in posed_prims.names if n in cages]
    if not matched:
        raise InputError(f"no mesh matches a cage name ({', '.join(sorted(cages))})", pose_file)
    times = posed_prims.times(matched)
    codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
    rest = bindings[0][4]
    hierarchy = _stored_rig(stage)
    if hierarchy is None:
        unknown = [n for n in posed_prims.names if n not in cages]
        unposed = [n for n in cages if n not in posed_prims]

        def rig_points(code) -> np.ndarray:
            v = rest.copy()
            for n in matched:
                v[cages[n]] = _checked(n, posed_prims.points(n, code), len(cages[n]), pose_file)
            return v
    else:
        rig_h, order = hierarchy
        matched = [c.name for c in order if c.name in posed_prims]
        unknown = [n for n in posed_prims.names if n not in {c.name for c in order}]
        unposed = [c.name for c in order if c.name not in posed_prims]

        def rig_points(
            code,
        ) -> np.ndarray:  # multi-level: parents first, changes propagate downward
            pose_h = rig_h.pose()
            for c in order:
                if c.name in posed_prims:
                    pts = posed_prims.points(c.name, code)
                    pose_h.move(c.name, _checked(c.name, pts, len(c.points), pose_file))
            return pose_h.positions()[: len(rest)]

    frames = [(code, rig_points(code)) for code in codes]
    layer = write_stage_layer(
        root.parent,
        options.layer,
        lambda st: _author_deformed(st, bindings, frames),
        force=options.force,
    )
    return DeformResult(
        layer=layer,
        time_samples=tuple(times),
        cages_posed=tuple(matched),
        ignored=tuple(unknown),
        unposed=tuple(unposed),
        meshes=tuple(str(b[0].GetPath()) for b in bindings),
    )


def _author_deformed(st, bindings: list, frames: list) -> None:
    for prim, A, B, faces, rest_v, _ in bindings:
        mesh = UsdGeom.Mesh(st.GetPrimAtPath(prim.GetPath()))
        attr, extent = mesh.GetPointsAttr(), mesh.GetExtentAttr()
        inv = np.linalg.inv(
            np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        )
        for code, v in frames:
            world = _deformed(A, B, faces, rest_v, v)
            local = (np.c_[world, np.ones(len(world))] @ inv)[:, :3]
            points = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(local, dtype=np.float32))
            attr.Set(points, code)
            extent.Set(UsdGeom.PointBased.ComputeExtent(points), code)  # the rest pose's is stale


def _stored_rig(stage):
    """For a multi-level rig stored in the asset: the rig rebuilt from its cage prims (cage points'
    coordinates only; mesh coordinates stay as bound) and the cages ordered parents first."""
    prims = [p for p in stage.Traverse() if "SutureCageAPI" in p.GetAppliedSchemas()]
    if not any(p.GetRelationship("suture:cage:parent").GetTargets() for p in prims):
        return None
    name_of = {p.GetPath(): p.GetCustomDataByKey("suture:cageName") or p.GetName() for p in prims}
    meshes, per_cage = [], {}
    for p in prims:
        m = UsdGeom.Mesh(p)
        pts = np.asarray(m.GetPointsAttr().Get(), dtype=np.float64)
        faces = np.asarray(m.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
        name = name_of[p.GetPath()]
        meshes.append((name, pts, faces))
        opts = {
            "coords": str(p.GetAttribute("suture:cage:coords").Get()),
            "h": float(p.GetAttribute("suture:cage:h").Get()),
        }
        names = p.GetAttribute("suture:cage:borderCages").Get()
        if names:
            opts["borders"] = dict(
                zip(names, map(float, p.GetAttribute("suture:cage:borderH").Get()), strict=True)
            )
        targets = p.GetRelationship("suture:cage:parent").GetTargets()
        if targets:
            opts["parent"] = name_of[targets[0]]
        per_cage[name] = opts
    rig = Rig.from_meshes(meshes, per_cage=per_cage)
    return rig, sorted(rig.all_cages, key=lambda c: -c.level)


@dataclass(frozen=True)
class InfluenceOptions:
    force: bool = False
    read: ReadOptions = ReadOptions()  # how the asset's layers are read


@dataclass(frozen=True)
class MeshInfluence:
    mesh: str
    mean_b: float


@dataclass(frozen=True)
class InfluenceResult(Result):
    layer: Path
    meshes: tuple[MeshInfluence, ...]


def influence_asset(
    asset_dir: Path, options: InfluenceOptions = InfluenceOptions()
) -> InfluenceResult:
    """Fig. 50's influence map: b as a blue-red displayColor primvar in ``influence.usda``."""
    root = root_layer_path(asset_dir)
    _, bindings = load_bindings(open_stage(root, None, options.read))

    def author(st) -> None:
        for prim, _, _, _, _, b in bindings:
            color = np.stack([b, np.zeros_like(b), 1.0 - b], axis=1).astype(
                np.float32
            )  # red: T alone, blue: J
            pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath(prim.GetPath())).CreatePrimvar(
                "displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex
            )
            pv.Set(Vt.Vec3fArray.FromNumpy(color))
            pv.BlockIndices()  # a weaker layer's indexed colours must not index these
            # drawn as the mesh's vertex colours, over its material (its renders and exports)
            pv.GetAttr().SetCustomDataByKey(VERTEX_COLORS, True)

    layer = write_stage_layer(root.parent, INFLUENCE_LAYER, author, force=options.force)
    return InfluenceResult(
        layer=layer,
        meshes=tuple(
            MeshInfluence(str(b[0].GetPath()), round(float(b[5].mean()), 4)) for b in bindings
        ),
    )
