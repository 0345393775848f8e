"""Reading a composed USD stage into the asset model."""

from __future__ import annotations

import glob
import re
from contextlib import nullcontext
from dataclasses import replace
from pathlib import Path

import numpy as np
from pxr import Ar, Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade
from suture.pipeline.core import usd_cameras, usd_curves, usd_instances
from suture.pipeline.core.channels import (
    CHANNELS,
    Channel,
    Packed,
    TextureUse,
    file_name,
    gltf_layout,
    name_packed,
    same_place,
    same_use,
    srgb_of,
)
from suture.pipeline.core.custom_data import custom_json
from suture.pipeline.core.diagnostics import Diagnostic, captured
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import input_folder, read_input, resolve_ref
from suture.pipeline.core.model import (
    Asset,
    FaceSubset,
    Indexed,
    Material,
    Mesh,
    Node,
    PointInstancer,
    Sampler,
    SkinWeights,
    Texture,
    TextureRef,
)
from suture.pipeline.core.names import unique_file
from suture.pipeline.core.normals import vertex_normals
from suture.pipeline.core.polygons import triangulate
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.texture_infos import map_texture_infos, reindexed
from suture.pipeline.core.usd_inputs import input_shader, input_value, is_output, producer
from suture.pipeline.core.usd_mdl import is_omnipbr, read_omnipbr
from suture.pipeline.core.usd_mtlx import is_materialx, read_materialx
from suture.pipeline.core.usd_paths import checked_layers, tf_message, tf_problem
from suture.pipeline.core.usd_skel_read import SkelReader, blend_shapes, mesh_skinning
from suture.pipeline.core.usd_write import (
    COLOUR_RULE,
    EXT_TEXTURES,
    KTX2_ATTR,
    NAME_KEY,
    VERTEX_COLORS,
)
from suture.pipeline.core.weld import weld, weld_wide

_IDENTITY = np.eye(4)
SLOTS = {
    "diffuseColor": "base_color",
    "emissiveColor": "emissive",
    "normal": "normal",
    "occlusion": "occlusion",
}


def _fan(
    counts: np.ndarray, indices: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangulates polygons (fans, concave ones by ``core.polygons``): (triangles, corner of each
    triangle corner, face of each triangle)."""
    n = len(counts)
    if n and len(indices) == 3 * n and (counts == 3).all():  # triangles: the same, without gathers
        tri = np.array(indices.reshape(n, 3))
        return tri, np.arange(3 * n, dtype=np.int64).reshape(n, 3), np.arange(n, dtype=np.int64)
    corners, face = triangulate(points, indices, counts)
    return indices[corners], corners, face


READER = "UsdPrimvarReader_float2"
_SMOOTH_SCHEMES = (UsdGeom.Tokens.catmullClark, UsdGeom.Tokens.loop)


def _source_name(prim: Usd.Prim) -> str:
    """The name the prim was made for where its own had to differ (``usd_write.keep_name``)."""
    name = prim.GetCustomDataByKey(NAME_KEY)
    return name if isinstance(name, str) else ""


def _transform2d(shader: UsdShade.Shader) -> np.ndarray:
    """A UsdTransform2d as a 3x3 matrix on st (column vectors): scale, then rotate (degrees,
    counter-clockwise), then translate, as UsdPreviewSurface defines it."""
    sx, sy = input_value(shader, "scale") or (1.0, 1.0)
    angle = np.radians(float(input_value(shader, "rotation") or 0.0))
    tx, ty = input_value(shader, "translation") or (0.0, 0.0)
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c * sx, -s * sy, tx], [s * sx, c * sy, ty], [0.0, 0.0, 1.0]])


class _Corners:
    """Each triangle corner's selection of a primvar's elements per interpolation, made on first
    use: the mesh corner (faceVarying), its point (vertex, varying), its face (uniform), 0
    (constant)."""

    def __init__(self, corner: np.ndarray, face: np.ndarray, idx: np.ndarray, in_order: bool):
        # in_order: ``corner`` is 0, 1, 2, ...: the mesh's own corners (its faces triangles)
        self.corner, self._face, self._idx, self.in_order = corner, face, idx, in_order
        self._made: dict[str, np.ndarray] = {}

    def of(self, interp: str) -> np.ndarray | None:
        if interp not in self._made:
            if interp in ("vertex", "varying"):
                self._made[interp] = self._idx[self.corner]
            elif interp == "faceVarying":
                self._made[interp] = self.corner
            elif interp == "uniform":
                self._made[interp] = np.repeat(self._face, 3)
            elif interp == "constant":
                self._made[interp] = np.zeros(len(self.corner), dtype=np.int64)
            else:
                return None
        return self._made[interp]


class StageReader:
    """Builds an Asset from a stage, resolving textures through their layers."""

    def __init__(
        self,
        stage: Usd.Stage,
        path: Path,
        time: Usd.TimeCode | None = None,
        allow_external: bool = False,
        allow_missing: bool = False,
        purposes: tuple[str, ...] = (),
        animations: bool = True,
    ) -> None:
        self.stage = stage
        self.animations = animations
        self.path = path
        self.allow_external, self.allow_missing = allow_external, allow_missing
        self.time = Usd.TimeCode.Default() if time is None else time
        root = stage.GetDefaultPrim() or stage.GetPseudoRoot()
        name = root.GetName() if root != stage.GetPseudoRoot() else path.stem
        self.asset = Asset(name=name, source=path)
        self.asset.meters_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
        if not stage.HasAuthoredMetadata(UsdGeom.Tokens.metersPerUnit):
            mpu = self.asset.meters_per_unit
            self.asset.warnings.append(
                f"metersPerUnit is not authored: read as USD's fallback, {mpu:g}"
                + (" (centimetres)" if mpu == 0.01 else "")
            )
        self.asset.up_axis = str(UsdGeom.GetStageUpAxis(stage))
        self.root = root
        self.node_index: dict[Sdf.Path, int] = {}
        self.material_index: dict[Sdf.Path, int] = {}
        self.texture_index: dict[str, int] = {}
        # textures read as packing sources, by resolved path: in the asset once a material uses
        # one as it is (``use_ref``); the textures suture makes of them (``packed``)
        self.texture_objects: dict[str, Texture] = {}
        self.texture_keys: dict[int, str] = {}  # id of a texture object -> its key
        # (authored path, USD's resolved path) -> (file, missing): each resolved (and a missing
        # one warned about) once
        self.resolved: dict[tuple[str, ...], tuple[str, bool]] = {}
        self.xcache = UsdGeom.XformCache(self.time)
        self.early_xcache: UsdGeom.XformCache | None = None  # at the earliest time (``_local``)
        self.skel = SkelReader(stage, self.asset, self._node)
        self.purposes = tuple(purposes)
        self.prototype_meshes: dict[tuple, int] = {}  # (USD prototype prim, material) -> mesh
        self.authored_on: set[str] = set()  # the prototype prims that meshes' paths name
        self.not_carried: set[str] = set()
        # surface kind -> the materials of that kind, which have no surface suture reads
        self.other_surfaces: dict[str, list[str]] = {}
        # materials whose colour suture read from their surface, which a mesh's displayColor does
        # not change (USD renderers draw it only under a material without one, or one reading it)
        self.colouring: set[int] = set()
        self.display_only = 0  # meshes whose displayColor such a material overrides
        self.unmarked: bool | None = None  # ``_unmarked_suture_asset``, once
        self.subdivided = 0  # meshes read with smooth normals as subdivision surfaces
        self.uv_transforms: dict[tuple[str, bytes], str] = {}  # (UV set, transform) -> its name
        self.transformed_sets: dict[str, tuple[str, np.ndarray]] = {}  # name -> (UV set, 3x3)
        self.mesh_primvars: set[str] | None = None

    def read(self) -> Asset:
        if self.root != self.stage.GetPseudoRoot():
            self.asset.extras = custom_json(self.root, "suture:gltfExtras")
            self.asset.extensions = custom_json(self.root, "suture:gltfExtensions")
        prims = list(
            Usd.PrimRange(self.root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        )
        for prim in prims:
            _check_types(prim, self.path)
        for prim in prims:  # materials first, in authored order, so their indices are stable
            if prim.IsA(UsdShade.Material):
                self._material(UsdShade.Material(prim))
        instanced: set[Sdf.Path] = set()  # prototypes of point instancers, read through them
        for prim in prims:
            if prim.IsA(UsdGeom.PointInstancer) and self._shown(prim):
                instanced.update(self._point_instancer(UsdGeom.PointInstancer(prim)))
        skipped = {"proxy": 0, "guide": 0}
        for prim in prims:
            if not prim.IsA(UsdGeom.Imageable) or any(
                prim.GetPath().HasPrefix(p) for p in instanced
            ):
                continue
            purpose = UsdGeom.Imageable(prim).ComputePurpose()
            if not self._shown(prim):
                if (
                    purpose in skipped
                    and prim.IsA(UsdGeom.Gprim)
                    and UsdGeom.Imageable(prim).ComputeVisibility(self.time)
                    != UsdGeom.Tokens.invisible
                ):
                    skipped[purpose] += 1
                continue
            if prim.IsA(UsdGeom.Mesh):
                self._mesh(prim)
            elif prim.IsA(UsdGeom.Points) or prim.IsA(UsdGeom.BasisCurves):
                self._curves(prim)
            elif prim.IsA(UsdGeom.Camera):
                self._attach(prim, "camera", self.asset.cameras, usd_cameras.read_camera(prim))
            elif prim.HasAPI(UsdLux.LightAPI):
                light = usd_cameras.read_light(prim)
                if light is None:
                    self.not_carried.add(f"{prim.GetTypeName()} lights")
                else:
                    self._attach(prim, "light", self.asset.lights, light)
            elif prim.IsA(UsdGeom.Gprim):
                self.not_carried.add(f"{prim.GetTypeName()} prims")
        # guide prims (cage rigs) and proxies are not part of the asset's geometry by default
        for purpose, n in skipped.items():
            if n and purpose != "guide":
                self.asset.warnings.append(
                    f"{n} {purpose}-purpose prim(s) skipped (include them with the {purpose} purpose)"
                )
        for kind in sorted(self.not_carried):
            self.asset.warnings.append(f"not carried: {kind}")
        for kind, paths in sorted(self.other_surfaces.items()):
            self.asset.warnings.append(
                f"{len(paths)} material(s) without a UsdPreviewSurface ({kind}), read as the "
                f"default material: {', '.join(paths[:3])}{', ...' if len(paths) > 3 else ''}"
            )
        if self.display_only:
            self.asset.warnings.append(
                f"{self.display_only} mesh(es) have a displayColor their material's colour "
                "overrides (as USD renderers draw them): kept for USD, not exported as vertex "
                "colours"
            )
        if self.subdivided:
            self.asset.warnings.append(
                f"{self.subdivided} mesh(es) are subdivision surfaces without normals "
                "(subdivisionScheme catmullClark, USD's fallback, or loop): read as their cages "
                "with smooth normals, not subdivided"
            )
        if not self.asset.meshes and not self.asset.curves:
            raise InputError("no meshes in the USD stage", self.path)
        name_packed(self.asset.textures)
        self.skel.default_weights()
        if self.animations:
            animated = [
                self.stage.GetPrimAtPath(p)
                for p in self.node_index
                if UsdGeom.Xformable(self.stage.GetPrimAtPath(p)).TransformMightBeTimeVarying()
            ]
            self.skel.read_animations(animated, self.node_index)
        self.asset.frames_per_second = float(self.stage.GetTimeCodesPerSecond())
        return self.asset

    def _shown(self, prim: Usd.Prim) -> bool:
        """Visible, and of the default or render purpose (or one the reader was asked to include)."""
        img = UsdGeom.Imageable(prim)
        if img.ComputeVisibility(self.time) == UsdGeom.Tokens.invisible:
            return False
        return img.ComputePurpose() in (
            UsdGeom.Tokens.default_,
            UsdGeom.Tokens.render,
            *self.purposes,
        )

    def _get(self, attr: Usd.Attribute):
        """The attribute's value at the read time; at the default time, an attribute with time
        samples and no default value is read at its earliest sample (a viewer shows the stage at
        its start, a cache exported from an animation has only samples)."""
        value = attr.Get(self.time)
        if value is None and self.time.IsDefault() and attr.GetNumTimeSamples():
            value = attr.Get(Usd.TimeCode.EarliestTime())
        return value

    def _local(self, prim: Usd.Prim) -> tuple[np.ndarray, bool]:
        """(the prim's local transform, whether it resets the transform stack: its parents'
        transforms do not apply), read as ``_get`` reads values."""
        local, resets = self.xcache.GetLocalTransformation(prim)
        xf = UsdGeom.Xformable(prim)
        if (
            self.time.IsDefault()
            and xf.GetTimeSamples()  # one call where no op has samples (most prims)
            and any(
                op.GetAttr().GetNumTimeSamples() and op.GetAttr().Get() is None
                for op in xf.GetOrderedXformOps()
            )
        ):
            if self.early_xcache is None:
                self.early_xcache = UsdGeom.XformCache(Usd.TimeCode.EarliestTime())
            local, resets = self.early_xcache.GetLocalTransformation(prim)
        return np.asarray(local, dtype=np.float64), bool(resets)

    def _parent_node(self, prim: Usd.Prim, resets: bool) -> int:
        """The node a prim of this transform hangs from: none when it resets the stack."""
        return -1 if resets else self._node(prim.GetParent())

    def _attach(self, prim: Usd.Prim, field: str, items: list, item) -> None:
        """A camera or light on its parent node (or a node of its own when it has a transform)."""
        items.append(item)
        local, resets = self._local(prim)
        parent = self._parent_node(prim, resets)
        if (
            resets
            or parent < 0
            or getattr(self.asset.nodes[parent], field) >= 0
            or not np.allclose(local, np.eye(4))
        ):
            parent = self._node(prim)
        setattr(self.asset.nodes[parent], field, len(items) - 1)

    def _point_instancer(self, pi: UsdGeom.PointInstancer) -> list[Sdf.Path]:
        """One PointInstancer per prototype: its meshes, with the rows that draw them."""
        idx, pos, rot, sc = usd_instances.read_point_instancer(pi, self.time)
        node = self._node(pi.GetPrim())
        protos = pi.GetPrototypesRel().GetTargets()
        inv = np.linalg.inv(np.asarray(self.xcache.GetLocalToWorldTransform(pi.GetPrim())))
        for k, path in enumerate(protos):
            rows = idx == k
            first = len(self.asset.meshes)
            # a prototype may itself be an instance (of a component other prims show too)
            at = self.stage.GetPrimAtPath(path)
            for prim in Usd.PrimRange(at, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
                if prim.IsA(UsdGeom.Mesh):
                    rel = np.asarray(self.xcache.GetLocalToWorldTransform(prim)) @ inv
                    self._mesh(prim, node, rel)
            if len(self.asset.meshes) > first and rows.any():
                self.asset.instancers.append(
                    PointInstancer(
                        node,
                        list(range(first, len(self.asset.meshes))),
                        pos[rows],
                        rot[rows],
                        sc[rows],
                        str(pi.GetPath()),
                    )
                )
        return list(protos)

    def _node(self, prim: Usd.Prim) -> int:
        """Index of the node of an Xformable prim (-1: the scene root). A prim without a transform
        of its own (a Scope, a typeless prim) is its parent's node; the default prim is a node only
        where its transform is not the identity."""
        if prim.IsPseudoRoot():
            return -1
        if prim.GetPath() in self.node_index:
            return self.node_index[prim.GetPath()]
        if not prim.IsA(UsdGeom.Xformable):
            return -1 if prim == self.root else self._node(prim.GetParent())
        local, resets = self._local(prim)
        if prim == self.root:
            if (
                np.array_equal(local, _IDENTITY)
                and not UsdGeom.Xformable(prim).TransformMightBeTimeVarying()
            ):
                return -1
            parent = -1
        else:
            parent = self._parent_node(prim, resets)
        node = Node(
            name=prim.GetName(),
            matrix=np.array(local, dtype=np.float64),
            parent=parent,
            path=str(prim.GetPath()),
            source_name=_source_name(prim),
        )
        node.extras = custom_json(prim, "suture:gltfExtras")
        self.asset.nodes.append(node)
        self.node_index[prim.GetPath()] = len(self.asset.nodes) - 1
        return len(self.asset.nodes) - 1

    def _mesh(
        self, prim: Usd.Prim, node: int | None = None, local: np.ndarray | None = None
    ) -> None:
        """Reads a mesh; ``node``/``local``: its node and transform inside a point instancer."""
        source = usd_instances.authoring_prim(prim)
        shared = None  # instances of one USD prototype bound to one material share a mesh
        if prim.IsInstanceProxy() and node is None:  # (a point instancer's draws its own)
            bound, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
            shared = (prim.GetPrimInPrototype().GetPath(), bound.GetPath() if bound else None)
            if shared in self.prototype_meshes:
                mesh = self.asset.meshes[self.prototype_meshes[shared]]
                mesh.instances.append(self._placement(prim, None, None))
                return
        m = UsdGeom.Mesh(prim)
        t = self.time
        pts = self._get(m.GetPointsAttr())
        counts = self._get(m.GetFaceVertexCountsAttr())
        idx = self._get(m.GetFaceVertexIndicesAttr())
        where = f"mesh {prim.GetPath()}"
        if pts is None or counts is None or idx is None or len(pts) == 0:
            self.asset.warnings.append(f"{where}: no points or faces; skipped")
            return
        points = np.asarray(pts, dtype=np.float64)
        counts = np.asarray(counts, dtype=np.int64)
        idx = np.asarray(idx, dtype=np.int64)
        if (
            counts.sum() != len(idx)
            or (len(counts) and counts.min() < 0)
            or (len(idx) and (idx.min() < 0 or idx.max() >= len(points)))
        ):
            raise InputError(
                f"{where}: faceVertexIndices do not match faceVertexCounts/points", self.path
            )
        if not np.all(np.isfinite(points)):
            raise InputError(f"{where}: points have NaN/Inf values", self.path)
        tri, corner, face = _fan(counts, idx, points)
        holes = self._get(m.GetHoleIndicesAttr())
        if holes is not None and len(holes):  # faces that are not drawn
            keep = ~np.isin(face, np.asarray(holes, dtype=np.int64))
            tri, corner, face = tri[keep], corner[keep], face[keep]
        # _fan's triangles are the faces themselves, their corners in order
        in_order = (
            len(tri) == len(counts) and len(idx) == 3 * len(counts) and bool((counts == 3).all())
        )
        if m.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded:
            tri, corner, in_order = tri[:, ::-1], corner[:, ::-1], False
        if tri.shape[0] == 0:
            self.asset.warnings.append(f"{where}: no triangles; skipped")
            return
        # Weld by position (and skin and blend-shape data) so 3D adjacency is exact (USD meshes may
        # repeat points).
        skel = self.skel.skeleton_of(prim)
        skinning = mesh_skinning(prim, len(points), self.asset.warnings) if skel else None
        targets = (
            blend_shapes(prim, len(points), idx[corner.reshape(-1)], self.asset.warnings)
            if skel
            else []
        )
        key = [points]
        if skinning is not None:
            key += [skinning[0], skinning[1]]
        key += [target.points for target in targets]
        key += [offsets for target in targets for _, offsets in target.inbetweens]
        first, inverse = weld_wide(np.hstack(key)) if len(key) > 1 else weld(points)
        mesh = Mesh(
            name=prim.GetName(),
            points=points[first],
            triangles=inverse[tri].astype(np.int32),
            path=str(prim.GetPath()),
        )
        if len(tri) != len(counts) or not (counts == 3).all():
            mesh.source_faces = face  # per-face data written back goes to the USD faces
        if skinning is not None:
            try:
                skin = self.skel.skin_for(prim, skel)
            except ValueError as e:
                raise InputError(f"{where}: {e}", self.path) from None
            mesh.skin = SkinWeights(skin, skinning[0][first], skinning[1][first])
        for target in targets:
            target.points = target.points[first]
            target.inbetweens = [(w, offsets[first]) for w, offsets in target.inbetweens]
        mesh.morph_targets = targets
        if skel is not None:
            self.skel.bound.append((len(self.asset.meshes), prim, skel))
        sel = _Corners(corner.reshape(-1), face, idx, in_order)
        flat_corner = sel.corner
        api = UsdGeom.PrimvarsAPI(prim)
        for pv in api.GetPrimvarsWithValues():
            name = pv.GetPrimvarName()
            role = pv.GetTypeName()
            data = self._corner_values(pv, sel, len(points), where)
            if data is None:
                continue
            if role in (
                Sdf.ValueTypeNames.TexCoord2fArray,
                Sdf.ValueTypeNames.TexCoord2dArray,
                Sdf.ValueTypeNames.Float2Array,
            ) and not name.startswith("suture:"):
                values = data.values.astype(np.float64)
                rest = prim.GetAttribute(f"suture:roundoff:{name}")
                r = rest.Get(t) if rest and rest.HasAuthoredValue() else None
                if r is not None and len(r) == len(values):
                    values = values + np.asarray(r, dtype=np.float64)
                mesh.uv_sets[str(name)] = Indexed(values, data.indices)
            elif name == "normals":
                mesh.normals = data
            elif name == "tangents":
                signs = api.GetPrimvar("tangentSigns")
                w = (
                    self._corner_values(signs, sel, len(points), where)
                    if signs and signs.HasValue()
                    else None
                )
                sign = (
                    w.corners().reshape(-1, 1) if w is not None else np.ones((len(flat_corner), 1))
                )
                mesh.tangents = Indexed.from_corners(
                    np.hstack([data.corners(), sign]).astype(np.float32)
                )
            elif name == "displayColor":
                alpha = api.GetPrimvar("displayOpacity")
                a = (
                    self._corner_values(alpha, sel, len(points), where)
                    if alpha and alpha.HasValue()
                    else None
                )
                rgba = np.hstack(
                    [
                        data.corners(),
                        a.corners().reshape(-1, 1)
                        if a is not None
                        else np.ones((len(flat_corner), 1)),
                    ]
                )
                mesh.colors = Indexed.from_corners(rgba.astype(np.float32))
            elif name.startswith("suture:"):
                mesh.attributes[str(name)[7:]] = data
        if mesh.normals is None and m.GetNormalsAttr().HasAuthoredValue():
            n = self._get(m.GetNormalsAttr())
            interp = m.GetNormalsInterpolation()
            arr = np.asarray(n, dtype=np.float32)
            chosen = sel.of(interp) if interp != "constant" else None
            if chosen is not None and len(arr) and chosen.max() < len(arr):
                mesh.normals = Indexed(arr, chosen.astype(np.int32))
        if mesh.normals is None and m.GetSubdivisionSchemeAttr().Get(t) in _SMOOTH_SCHEMES:
            # a subdivision surface (USD's default scheme) is drawn smooth: its cage is read with
            # the smooth vertex normals its points share (creases are not sharpened)
            left = m.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded
            hole = np.asarray(holes if holes is not None else [], dtype=np.int64)
            hole = hole[(hole >= 0) & (hole < len(counts))]  # the hole faces it has
            vn = vertex_normals(points, counts, idx, left, hole)
            mesh.normals = Indexed(vn.astype(np.float32), sel.of("vertex").astype(np.int32))
            self.subdivided += 1
        mesh.extras = custom_json(prim, "suture:gltfExtras")
        mesh.extensions = self._extensions(prim)
        group = prim.GetCustomDataByKey("suture:gltfMesh")
        mesh.group = group if isinstance(group, str) else ""
        mesh.node = self._placement(prim, node, local)
        mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        if mat:
            mesh.material = self._material(mat)
        mesh.subsets = self._subsets(prim, face, len(counts), mesh.material, where)
        if mesh.colors is not None and not self._vertex_colours(prim, mesh):
            mesh.colors, mesh.display_colors = None, mesh.colors
            self.display_only += 1
        if self.transformed_sets:
            self._transformed_uvs(mesh)
        mesh.double_sided = bool(m.GetDoubleSidedAttr().Get())
        if shared is not None:  # the first instance of a prototype
            self.prototype_meshes[shared] = len(self.asset.meshes)
            if source != prim and str(source.GetPath()) not in self.authored_on:
                mesh.path = str(source.GetPath())  # stages author on the prototype
                self.authored_on.add(mesh.path)
        self.asset.meshes.append(mesh)

    def _vertex_colours(self, prim: Usd.Prim, mesh: Mesh) -> bool:
        """Whether a mesh's displayColor is vertex colours multiplying its material's colour (as
        glTF's COLOR_0): suture wrote it so (or wrote the asset before it marked them), or a
        material on some of its faces does not give their colour."""
        attr = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor").GetAttr()
        if attr.GetCustomDataByKey(VERTEX_COLORS) or prim.GetCustomDataByKey("suture:gltfMesh"):
            return True
        if self._unmarked_suture_asset():
            return True
        covered = sum(len(s.triangles) for s in mesh.subsets) >= len(mesh.triangles)
        materials = {s.material for s in mesh.subsets} | (set() if covered else {mesh.material})
        return not all(m in self.colouring for m in materials)

    def _unmarked_suture_asset(self) -> bool:
        """Whether the stage is a suture asset written before displayColors were marked."""
        if self.unmarked is None:
            root = self.stage.GetDefaultPrim()
            self.unmarked = bool(
                root
                and "SutureAssetAPI" in root.GetAppliedSchemas()
                and not root.GetCustomDataByKey(COLOUR_RULE)
            )
        return self.unmarked

    def _subsets(
        self, prim: Usd.Prim, face: np.ndarray, faces: int, own: int, where: str
    ) -> list[FaceSubset]:
        """The mesh's GeomSubsets of the materialBind family bound to another material than its
        own, as triangles (``face``: the USD face of each triangle). A face named by two subsets
        keeps the first's material, one the mesh does not have is left out (each with a warning)."""
        subsets = UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()
        if not subsets:
            return []
        owner = np.full(faces, -1, dtype=np.int64)
        found: list[tuple[str, int]] = []
        for subset in subsets:
            name = subset.GetPrim().GetName()
            if subset.GetElementTypeAttr().Get() != UsdGeom.Tokens.face:
                continue  # USD defines only face subsets
            mat, _ = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()
            material = self._material(mat) if mat else own
            indices = np.asarray(self._get(subset.GetIndicesAttr()) or [], dtype=np.int64)
            outside = (indices < 0) | (indices >= faces)
            if outside.any():
                self.asset.warnings.append(
                    f"{where}: GeomSubset {name} names {int(outside.sum())} faces the mesh does "
                    f"not have (of {faces}); they are left out"
                )
                indices = indices[~outside]
            taken = owner[indices] >= 0
            if taken.any():
                self.asset.warnings.append(
                    f"{where}: GeomSubset {name} names {int(taken.sum())} faces an earlier "
                    "materialBind subset has; they keep its material"
                )
                indices = indices[~taken]
            owner[indices] = len(found)
            found.append((name, material))
        of_triangle = owner[face]
        out = []
        for k, (name, material) in enumerate(found):
            rows = np.flatnonzero(of_triangle == k).astype(np.int32)
            if material != own and len(rows):
                out.append(FaceSubset(name, rows, material))
        return out

    def _curves(self, prim: Usd.Prim) -> None:
        """Points and linear BasisCurves as glTF point and line primitives."""
        c = usd_curves.read_curves(prim, self.time)
        if isinstance(c, str):
            self.not_carried.add(c)
            return
        if len(c.points) == 0:
            self.asset.warnings.append(f"{prim.GetTypeName()} {prim.GetPath()}: no points; skipped")
            return
        c.node = self._placement(prim, None, None)
        c.path = str(prim.GetPath())
        mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        if mat:
            c.material = self._material(mat)
        self.asset.curves.append(c)

    def _placement(self, prim: Usd.Prim, node: int | None, local: np.ndarray | None) -> int:
        """The node a mesh hangs from; its own transform, if any, becomes a node of its own."""
        if local is None:
            local, resets = self._local(prim)
            parent = self._parent_node(prim, resets) if node is None else node
        else:
            parent = node if node is not None else self._node(prim.GetParent())
        if not np.array_equal(local, _IDENTITY):  # exactly: any other matrix is a node of its own
            self.asset.nodes.append(
                Node(name=f"{prim.GetName()}_xform", matrix=np.array(local), parent=parent)
            )
            parent = len(self.asset.nodes) - 1
        return parent

    def _corner_values(self, pv, corners: _Corners, npoints, where) -> Indexed | None:
        values = self._get(pv.GetAttr())
        if values is None:
            return None
        arr = np.asarray(values)
        if arr.dtype.kind not in "fiu":
            return None
        arr = arr.astype(np.float64 if arr.dtype == np.float64 else np.float32)
        interp = pv.GetInterpolation()
        sel = corners.of(interp)  # only the interpolation's own selection is made
        if sel is None:
            return None
        if pv.IsIndexed():
            ind = np.asarray(self._get(pv.GetIndicesAttr()), dtype=np.int64)
            if len(ind) == 0 or sel.max() >= len(ind) or ind.min() < 0 or ind.max() >= len(arr):
                raise InputError(
                    f"{where}: primvar {pv.GetPrimvarName()} indices out of range", self.path
                )
            if interp == "faceVarying" and corners.in_order and len(ind) == len(sel):
                return Indexed(arr, ind.astype(np.int32))  # ind[sel] is ind itself
            sel = ind[sel]
        elif len(arr) == 0 or sel.max() >= len(arr):
            raise InputError(
                f"{where}: primvar {pv.GetPrimvarName()} has {len(arr)} values, too few for {interp}",
                self.path,
            )
        return Indexed(arr, sel.astype(np.int32))

    def _texture_object(
        self, f: Usd.Attribute | None, shader: UsdShade.Shader | None, ap: Sdf.AssetPath = None
    ) -> tuple[str, Texture] | None:
        """(its key, the texture) an asset-valued attribute names (``ap``: one of an asset array
        attribute's), read by the path rules once; None when it names none. ``shader``: the
        UsdUVTexture holding it (its KTX2 original)."""
        if ap is None:
            ap = f.Get() if f is not None else None
        if not isinstance(ap, Sdf.AssetPath) or not ap.path:
            return None
        where: tuple[str, ...] = (ap.path, ap.resolvedPath)  # a file USD found
        if not ap.resolvedPath:  # one it did not: relative to the layer naming it
            stack = f.GetPropertyStack(Usd.TimeCode.Default())
            where = (ap.path, "", stack[0].layer.identifier if stack else "")
        if where not in self.resolved:  # resolved once (a missing file: one warning)
            self.resolved[where] = self._resolve_texture(f, ap)
        resolved, missing = self.resolved[where]
        key = resolved
        if key not in self.texture_objects:
            name = self._texture_name(ap.path)
            data = None
            if "[" in resolved and not missing:  # a file inside a .usdz package
                asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
                data = bytes(asset.GetBuffer()) if asset else None
            tex = Texture(path=Path(resolved), name=name, data=data, missing=missing)
            if shader is not None:
                tex.ktx2 = self._ktx2_original(shader)
                tex.ktx2_fallback = bool(shader.GetPrim().GetCustomDataByKey("suture:ktx2Fallback"))
            self.texture_objects[key] = tex
            self.texture_keys[id(tex)] = key
        return key, self.texture_objects[key]

    def _register(self, key: str) -> int:
        if key not in self.texture_index:
            self.asset.textures.append(self.texture_objects[key])
            self.texture_index[key] = len(self.asset.textures) - 1
        return self.texture_index[key]

    def file_texture(
        self, f: Usd.Attribute | None, shader: UsdShade.Shader | None = None
    ) -> int | None:
        """The index of the texture an asset-valued attribute names in the asset, None when it
        names none."""
        found = self._texture_object(f, shader)
        return None if found is None else self._register(found[0])

    def use_ref(self, use: TextureUse) -> TextureRef:
        """A packing source's texture used as it is: in the asset, and the material's reference."""
        key = self.texture_keys[id(use.source.texture)]
        return replace(use.ref, texture=self._register(key))

    def texture_use(
        self, f: Usd.Attribute, ref: TextureRef, k: int | None, scale=None, bias=None, srgb=None,
        shader: object = None,
    ) -> TextureUse | None:  # fmt: skip
        """The texture ``f`` names as a packing source (not in the asset until ``use_ref``):
        channel ``k`` (None: rgb), ``value * scale + bias``, ``srgb`` as ``Channel`` takes it;
        ``ref`` the UV set and sampler it is read through."""
        found = self._texture_object(f, shader if isinstance(shader, UsdShade.Shader) else None)
        if found is None:
            return None
        j = 0 if k is None else k
        scale = 1.0 if scale is None else float(scale[j])
        bias = 0.0 if bias is None else float(bias[j])
        source = Channel(found[1], j, scale, bias, srgb if k is not None else False)
        return TextureUse(shader, ref, k, source)

    def _texture(self, shader: UsdShade.Shader, register: bool = True) -> TextureRef | None:
        """A UsdUVTexture's use: its texture (in the asset unless not ``register``: then the
        index is -1, ``use_ref`` gives it), UV set and sampler."""
        found = self._texture_object(producer(shader, "file"), shader)
        if found is None:
            return None
        index = self._register(found[0]) if register else -1
        sampler = Sampler()
        for attr, field in (("wrapS", "wrap_s"), ("wrapT", "wrap_t")):
            v = input_value(shader, attr)
            if v in ("repeat", "clamp", "mirror"):
                setattr(sampler, field, str(v))
            elif v == "black":
                setattr(sampler, field, "clamp")
        prim = shader.GetPrim()
        sampler.mag_filter = prim.GetCustomDataByKey("suture:magFilter") or sampler.mag_filter
        sampler.min_filter = prim.GetCustomDataByKey("suture:minFilter") or sampler.min_filter
        uv_set = "st"
        reader, kind = input_shader(shader, "st", READER, "UsdTransform2d")
        moved = reader if kind == "UsdTransform2d" else None
        if moved is not None:  # the UVs it reads, transformed: a UV set of their own
            reader, _ = input_shader(moved, "in", READER)
        if reader is not None:
            vn = input_value(reader, "varname")
            if vn:
                uv_set = str(vn)
        if moved is not None:
            uv_set = self.transformed_set(uv_set, _transform2d(moved))
        scale = prim.GetCustomDataByKey("suture:scale")
        return TextureRef(
            texture=index,
            uv_set=uv_set,
            sampler=sampler,
            scale=float(scale) if scale is not None else 1.0,
        )

    def _extensions(self, prim: Usd.Prim) -> dict | None:
        """A prim's passed-through glTF extensions, their textures read from ``suture:gltfTextures``
        (by the path rules) into the asset's textures."""
        ext = custom_json(prim, "suture:gltfExtensions")
        attr = prim.GetAttribute(EXT_TEXTURES)
        files = list(attr.Get() or []) if ext and attr else []
        index: dict[int, int] = {}
        for k, ap in enumerate(files):
            found = self._texture_object(attr, None, ap)
            if found is not None:
                index[k] = self._register(found[0])
        return map_texture_infos(ext, reindexed(index.get)) if ext else None

    def transformed_set(self, source: str, xf: np.ndarray) -> str:
        """The name of the UV set ``source`` through ``xf`` (a UsdTransform2d), made by the meshes
        that read it (``_transformed_uvs``); one per distinct transform."""
        if np.allclose(xf, np.eye(3), rtol=0, atol=0):
            return source
        key = (source, xf.tobytes())
        if key not in self.uv_transforms:
            taken = self._primvar_names() | set(self.transformed_sets)
            n = len(self.uv_transforms)
            while f"{source}_transform{n}" in taken:  # a mesh's own primvar keeps its name
                n += 1
            self.uv_transforms[key] = f"{source}_transform{n}"
            self.transformed_sets[self.uv_transforms[key]] = (source, xf)
        return self.uv_transforms[key]

    def _primvar_names(self) -> set[str]:
        """The primvar names of the stage's meshes (read once, where a transform needs them)."""
        if self.mesh_primvars is None:
            self.mesh_primvars = {
                str(pv.GetPrimvarName())
                for prim in Usd.PrimRange(self.root, Usd.TraverseInstanceProxies())
                if prim.IsA(UsdGeom.Mesh)
                for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvars()
            }
        return self.mesh_primvars

    def _transformed_uvs(self, mesh: Mesh) -> None:
        """The transformed UV sets the mesh's materials read, from its own sets."""
        wanted = {
            ref.uv_set
            for k in mesh.drawn_materials()
            for ref in self.asset.materials[k].texture_refs().values()
        }
        for name in sorted(wanted & set(self.transformed_sets)):
            source, xf = self.transformed_sets[name]
            uv = mesh.uv_sets.get(source)
            if uv is not None:
                mesh.uv_sets[name] = Indexed(uv.values @ xf[:2, :2].T + xf[:2, 2], uv.indices)

    def _texture_name(self, written: str) -> str:
        """A file name for a texture, unique among the asset's (those suture packs are named last,
        ``name_packed``: a file of the input keeps its name)."""
        name = Path(written.replace("\\", "/").split("[")[-1].rstrip("]")).name
        taken = {t.name for t in self.asset.textures if not isinstance(t.make, Packed)}
        return unique_file(name, taken | {t.name for t in self.texture_objects.values()})

    def _ktx2_original(self, shader: UsdShade.Shader) -> bytes | None:
        """The KTX2 file a suture texture was decoded from (``suture:ktx2``), for glTF export;
        when it is gone the texture is exported as its PNG, with a warning."""
        attr = shader.GetPrim().GetAttribute(KTX2_ATTR)
        ap = attr.Get() if attr else None
        if not isinstance(ap, Sdf.AssetPath) or not ap.path:
            return None
        try:
            resolved, _missing = self._resolve_texture(attr, ap, allow_missing=False)
        except MissingFile as e:
            self.asset.warnings.append(f"{e.problem}: the texture is exported as its PNG")
            return None
        if "[" in resolved:  # inside a .usdz package
            found = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
            return bytes(found.GetBuffer()) if found else None
        return read_input(Path(resolved), "texture")

    def _resolve_texture(
        self,
        f: UsdShade.Input | Usd.Attribute,
        ap: Sdf.AssetPath,
        allow_missing: bool | None = None,
    ) -> tuple[str, bool]:
        """(the file a texture input names, whether it is missing), by the path rules; backslashes
        are read as separators."""
        written = ap.path
        attr = f if isinstance(f, Usd.Attribute) else f.GetAttr()
        stack = attr.GetPropertyStack(Usd.TimeCode.Default())
        layer = stack[0].layer if stack else self.stage.GetRootLayer()
        if "[" in ap.resolvedPath:  # a file inside a .usdz package
            return ap.resolvedPath, False
        folder = Path(layer.realPath).parent if layer.realPath else self.path.parent
        try:
            real = resolve_ref(
                written,
                Path(layer.realPath or self.path),
                "texture",
                self.allow_external,
                self.asset.warnings,
                folder,
                input_folder(self.path),
            )
        except MissingFile as e:
            if "<UDIM>" in written or "<UVTILE>" in written:
                rel = Path(written.replace("\\", "/"))
                pattern = re.sub(r"<UDIM>|<UVTILE>", "*", glob.escape(rel.name))
                tiles = (
                    len(list((folder / rel.parent).glob(pattern))) if not rel.is_absolute() else 0
                )
                e = MissingFile(
                    f"texture '{written}' is a UDIM tile set ({tiles} tile{'s' * (tiles != 1)} beside it), which "
                    "suture does not read: one texture per material slot",
                    e.path,
                    written,
                )
            if not (self.allow_missing if allow_missing is None else allow_missing):
                raise MissingFile(
                    f"{e.problem} (shader {f.GetPrim().GetPath()})", e.path, written
                ) from None
            self.asset.warnings.append(f"{e.problem}; the material keeps its path")
            return written.replace("\\", "/"), True
        return str(real), False

    def _material(self, material: UsdShade.Material) -> int:
        path = material.GetPath()
        if path in self.material_index:
            return self.material_index[path]
        mat = Material(
            name=material.GetPrim().GetName(), source_name=_source_name(material.GetPrim())
        )
        surf = material.ComputeSurfaceSource()[0]
        colours = True  # its surface gives the colour (a displayColor does not change it)
        if surf and surf.GetIdAttr().Get() == "UsdPreviewSurface":
            colours = self._preview_surface(UsdShade.Shader(surf), mat)
        elif (mdl := material.ComputeSurfaceSource("mdl")[0]) and is_omnipbr(UsdShade.Shader(mdl)):
            read_omnipbr(self, UsdShade.Shader(mdl), mat)
        elif (mtlx := material.ComputeSurfaceSource("mtlx")[0]) and is_materialx(
            UsdShade.Shader(mtlx)
        ):
            read_materialx(self, UsdShade.Shader(mtlx), mat)
        else:
            self.other_surfaces.setdefault(_surface_kind(material), []).append(str(path))
            colours = False
        prim = material.GetPrim()
        mat.alpha_mode = prim.GetCustomDataByKey("suture:alphaMode") or mat.alpha_mode
        mat.double_sided = bool(prim.GetCustomDataByKey("suture:doubleSided") or False)
        mat.extras = custom_json(prim, "suture:gltfExtras")
        mat.extensions = self._extensions(prim)
        self.asset.materials.append(mat)
        self.material_index[path] = len(self.asset.materials) - 1
        if colours:
            self.colouring.add(self.material_index[path])
        return self.material_index[path]

    def _preview_surface(self, surf: UsdShade.Shader, mat: Material) -> bool:
        """Reads a UsdPreviewSurface into ``mat``; whether it gives the colour itself (False:
        its diffuseColor is the mesh's displayColor, through a primvar reader)."""

        def source(name: str):
            return input_shader(surf, name, "UsdUVTexture")[0]

        def value(name: str, default):
            v = input_value(surf, name)
            return default if v is None else v

        def tex_scale(sh) -> tuple:
            v = input_value(sh, "scale")
            return tuple(float(x) for x in v) if v is not None else (1.0, 1.0, 1.0, 1.0)

        opacity = float(value("opacity", 1.0))
        opacity_from = producer(surf, "opacity")
        vertex_colour = self._reads_display_color(surf)
        base = self._channel(surf, "diffuseColor")
        op = self._channel(surf, "opacity") if opacity_from is not None else None
        if base is not None and (op is None or (op.channel == 3 and same_use(base, op))):
            mat.base_color = self.use_ref(base)
            mat.base_color_factor = tex_scale(base.shader)
        elif op is not None:  # an opacity map: glTF reads opacity from the base colour's alpha
            if base is not None:
                r, g, b = tex_scale(base.shader)[:3]
            else:
                r, g, b = (
                    (1.0, 1.0, 1.0)
                    if vertex_colour
                    else (float(x) for x in value("diffuseColor", (0.18, 0.18, 0.18)))
                )
            mat.base_color_factor = (r, g, b, 1.0)
            mat.base_color = self.base_with_alpha(mat, base, op)
        elif vertex_colour:  # the vertex colours are the colour
            mat.base_color_factor = (1.0, 1.0, 1.0, opacity)
        else:
            c = value("diffuseColor", (0.18, 0.18, 0.18))
            mat.base_color_factor = (float(c[0]), float(c[1]), float(c[2]), opacity)
        if opacity_from is not None and (is_output(opacity_from) or opacity < 1.0):
            mat.alpha_mode = "BLEND"
        if surf.GetInput("opacityThreshold") and float(value("opacityThreshold", 0.0)) > 0:
            mat.alpha_mode = "MASK"
            mat.alpha_cutoff = float(value("opacityThreshold", 0.5))
        rough, metal = self._channel(surf, "roughness"), self._channel(surf, "metallic")
        self.metal_rough(
            mat, rough, metal, float(value("roughness", 0.5)), float(value("metallic", 0.0))
        )
        em = source("emissiveColor")
        if em is not None:
            mat.emissive = self._texture(em)
            mat.emissive_factor = tex_scale(em)[:3]
        else:
            mat.emissive_factor = tuple(float(x) for x in value("emissiveColor", (0.0, 0.0, 0.0)))
        nm = source("normal")
        if nm is not None:
            mat.normal = self._texture(nm)
        oc = self._channel(surf, "occlusion")
        if oc is not None and oc.channel in (0, None) and oc.plain:
            mat.occlusion = self.use_ref(oc)
        elif oc is not None:  # glTF reads occlusion from R, as it is
            mat.occlusion = self.packed(mat, "occlusion", (oc.source, 1.0, 1.0, 1.0), oc)
        return not vertex_colour

    @staticmethod
    def _reads_display_color(surf: UsdShade.Shader) -> bool:
        reader, _ = input_shader(
            surf, "diffuseColor", "UsdPrimvarReader_float3", "UsdPrimvarReader_float4"
        )
        return reader is not None and str(input_value(reader, "varname")) == "displayColor"

    def _channel(self, surf: UsdShade.Shader, name: str) -> TextureUse | None:
        """The UsdUVTexture output that gives a shader input its value, as a packing source."""
        attr = producer(surf, name)
        if attr is None or not is_output(attr):
            return None
        shader = UsdShade.Shader(attr.GetPrim())
        if shader.GetIdAttr().Get() != "UsdUVTexture":
            return None
        ref = self._texture(shader, register=False)
        if ref is None:
            return None
        k = CHANNELS.get(str(UsdShade.Utils.GetBaseNameAndType(attr.GetName())[0]))
        return self.texture_use(
            producer(shader, "file"),
            ref,
            k,
            input_value(shader, "scale"),
            input_value(shader, "bias"),
            srgb_of(str(input_value(shader, "sourceColorSpace"))),  # else auto; rgb: never
            shader,
        )

    def metal_rough(
        self,
        mat: Material,
        rough: TextureUse | None,
        metal: TextureUse | None,
        rough_value: float,
        metal_value: float,
    ) -> None:
        """A material's roughness and metallic as glTF holds them, from their textures' channels
        (None: the value alone): one texture in glTF's layout as it is (its scales the factors),
        else a texture packed of them (a value in the factor, its channel 1)."""
        if gltf_layout(rough, metal):
            mat.metallic_roughness = self.use_ref(rough)
            mat.roughness_factor, mat.metallic_factor = rough.source.scale, metal.source.scale
            return
        mat.roughness_factor = 1.0 if rough else rough_value
        mat.metallic_factor = 1.0 if metal else metal_value
        if rough is not None or metal is not None:
            sources = (1.0, rough.source if rough else 1.0, metal.source if metal else 1.0, 1.0)
            mat.metallic_roughness = self.packed(mat, "metallicRoughness", sources, rough, metal)

    def base_with_alpha(
        self, mat: Material, base: TextureUse | None, alpha: TextureUse
    ) -> TextureRef:
        """A base colour texture whose alpha is ``alpha``'s channel (glTF reads opacity there):
        ``base``'s colour as it is, else white."""
        rgb = (
            tuple(Channel(base.source.texture, k) for k in range(3))
            if base is not None
            else (1.0, 1.0, 1.0)
        )
        return self.packed(mat, "baseColor", (*rgb, alpha.source), base, alpha)

    def packed(self, mat: Material, slot: str, sources: tuple, *uses) -> TextureRef:
        """A texture suture makes of ``sources`` (``core.channels``), read through the UV set and
        sampler of the first of ``uses`` (the textures' channels it is made of). A missing
        texture's channel takes its shader's fallback (UsdUVTexture's ``fallback``, else 0 and
        alpha 1), with a warning."""
        uses = [u for u in uses if u is not None]
        first = uses[0].ref
        what = f"material {mat.name}: the {slot} texture glTF reads"
        if any(not same_place(u.ref, first) for u in uses):
            self.asset.warnings.append(
                f"{what} is made of textures read through different UV sets or samplers: all "
                f"are read through {first.uv_set}'s"
            )
        out = []
        for c in sources:
            if isinstance(c, Channel) and c.texture.missing:
                shader = next((u.shader for u in uses if u.source.texture is c.texture), None)
                fallback = (
                    input_value(shader, "fallback") if isinstance(shader, UsdShade.Shader) else None
                ) or (0.0, 0.0, 0.0, 1.0)
                c = float(fallback[c.channel if c.channel < 4 else 0])
                self.asset.warnings.append(
                    f"{what} takes {c:g} where a missing texture's channel would be"
                )
            out.append(c)
        packed = Packed(tuple(out))
        key = ("packed", packed.key())
        if key not in self.texture_index:
            self.asset.textures.append(packed.texture(file_name(mat.name, slot)))
            self.texture_index[key] = len(self.asset.textures) - 1
        return TextureRef(self.texture_index[key], first.uv_set, first.sampler, first.scale)


def _surface_kind(material: UsdShade.Material) -> str:
    """What a material's surface is where it is no UsdPreviewSurface: the shader of another render
    context (an MDL module such as Omniverse's OmniPBR.mdl, a MaterialX node), else none."""
    for context in ("mdl", "mtlx", "ri", "arnold"):
        shader = material.ComputeSurfaceSource(context)[0]
        if not shader:
            continue
        asset = shader.GetSourceAsset("mdl") if context == "mdl" else None
        if asset and asset.path:
            return f"MDL {Path(asset.path).name}"
        ident = shader.GetIdAttr().Get() or shader.GetPrim().GetTypeName()
        return f"{context} shader {ident}"
    return "no surface shader"


def read_stage(
    stage: Usd.Stage,
    path: Path,
    time: Usd.TimeCode | None = None,
    read: ReadOptions = ReadOptions(),
    animations: bool = True,
) -> Asset:
    """The asset model of a composed stage: prims of the default and render purposes (and of
    ``read.include_purposes``, e.g. ("proxy", "guide")) that are visible; references, payloads and
    the selected variants as composed; instances read once, as prototypes placed at several nodes;
    textures by the path rules (``core.files``) as ``read`` allows. ``animations=False`` leaves the clips out (``asset.animations``
    empty): a reader of one time, such as the renderer, does not pay for every sample of every
    channel."""
    reader = StageReader(stage, path, time, read.allow_external, read.allow_missing,
                         read.include_purposes, animations)  # fmt: skip
    try:
        return reader.read()
    except (TypeError, ValueError, IndexError, KeyError, np.linalg.LinAlgError) as e:
        # a value of the wrong type or shape (an unregistered type name, a ragged array, a
        # singular bind matrix): the file's data, not a bug of the reader's
        raise InputError(f"malformed USD data ({type(e).__name__}: {e})", path) from e
    except Tf.ErrorException as e:  # composition errors: an attribute where a relationship goes
        raise InputError(f"malformed USD: {tf_problem(e)}", path) from e
    finally:  # the skeleton reader holds the reader's node method: free the stage without the GC
        reader.skel = None


def open_stage(
    path: Path,
    diagnostics: list[Diagnostic] | None = None,
    read: ReadOptions = ReadOptions(),
    warnings: list[str] | None = None,
) -> Usd.Stage:
    """Opens a USD file, turning USD's errors into a one-line InputError; with a ``diagnostics``
    list, the warnings it posts go there instead of to stderr (without one, they go to an enclosing
    ``diagnostics.captured()`` block, if any). Its layers are checked by the path rules first
    (``core.usd_paths``): outside the input's folder only with ``read.allow_external``; a missing
    one is an error unless ``read.allow_missing`` (then a line in ``warnings``)."""
    layers = checked_layers(Path(path), read.allow_external, read.allow_missing, warnings)  # noqa: F841
    try:
        with captured() if diagnostics is not None else nullcontext([]) as found:
            stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as e:
        msg = tf_message(e).splitlines()
        detail = next((ln.strip() for ln in reversed(msg) if ln.strip()), "unreadable USD file")
        raise InputError(f"cannot open USD: {detail}", path) from None
    if diagnostics is not None:
        diagnostics.extend(found)
    if stage is None:
        raise InputError("cannot open USD file", path)
    return stage


def _shape(type_name: Sdf.ValueTypeName) -> tuple[bool, str, int]:
    """What a reader relies on in a value type: array or not, its kind and element width (a
    ``double3[] points`` reads as well as ``point3f[]``; a ``string[] points`` does not)."""
    d = type_name.scalarType.defaultValue
    kind = (
        "text"
        if isinstance(d, str)
        else type(d).__name__
        if isinstance(d, Sdf.AssetPath)
        else "number"
    )
    width = len(d) if hasattr(d, "__len__") and kind == "number" else 1
    return type_name.isArray, kind, width


_SHAPES: dict[str, tuple[bool, str, int]] = {}  # value type name -> its _shape


def _shape_of(type_name: str) -> tuple[bool, str, int] | None:
    """``_shape`` of the value type of this name, None for an unknown one (a known one's kept by
    name: stages have a few type names and many attributes)."""
    shape = _SHAPES.get(type_name)
    if shape is None:
        found = Sdf.ValueTypeNames.Find(type_name)
        if not found:
            return None
        shape = _SHAPES[type_name] = _shape(found)
    return shape


def _check_types(prim: Usd.Prim, path: Path) -> None:
    """Refuses an attribute whose strongest opinion is of an unknown value type, or of another
    shape than its schema declares (``point1f[] points``, ``float points``): the readers rely on the schema's types."""
    definition = prim.GetPrimDefinition()
    for attr in prim.GetAuthoredAttributes():
        stack = attr.GetPropertyStack(Usd.TimeCode.Default())
        if not stack:
            continue
        written = str(stack[0].typeName)
        shape = _shape_of(written)
        if shape is None:
            raise InputError(f"{attr.GetPath()}: unknown value type '{written}'", path)
        spec = definition.GetAttributeDefinition(attr.GetName()) if definition else None
        declared = spec.GetTypeName() if spec else None
        if declared and shape != _shape_of(str(declared)):
            raise InputError(
                f"{attr.GetPath()}: declared {written}, its schema says {declared}", path
            )
