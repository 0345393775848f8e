"""The in-memory asset model every stage reads and writes.

Plain dataclasses over numpy arrays, in the spirit of trimesh:

* ``Mesh.points`` are welded by position (float64 or float32, shape (V, 3)),
  ``Mesh.triangles`` index them (int32, shape (T, 3)), so 3D adjacency is exact.
* Every per-corner attribute (UV sets, normals, colors) is an ``Indexed``
  array: ``values[indices]`` gives one row per corner, corner ``3 * t + k``
  being corner ``k`` of triangle ``t``. A UV seam is exactly an edge whose two
  faces disagree in UV.
* Per-point data (skin weights, morph-target point offsets) rides along the
  welded points: the readers weld by position *and* that data, so no point
  is given a weight or an offset it did not have.
* UVs use the USD ``st`` convention (v up); glTF's (v down) is flipped on the
  way in and out. UV values are float64 so that the flip is exact and a glTF
  round trip returns every float32 UV bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import MissingFile
from suture.pipeline.core.files import read_input
from suture.pipeline.core.transforms import compose, decompose
from suture.pipeline.core.weld import weld


@dataclass
class Indexed:
    """A per-corner attribute stored as distinct values plus one index per corner."""

    values: np.ndarray
    indices: np.ndarray

    def corners(self) -> np.ndarray:
        """One row per corner."""
        return self.values[self.indices]

    @classmethod
    def from_corners(cls, corners: np.ndarray) -> Indexed:
        """Indexes a per-corner array by exact value (first-occurrence order)."""
        first, inverse = weld(corners)
        return cls(np.ascontiguousarray(corners[first]), inverse)


@dataclass
class Sampler:
    """glTF sampler state (names follow glTF: repeat, clamp, mirror; linear, nearest)."""

    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    mag_filter: str = "linear"
    min_filter: str = "linear_mipmap_linear"


@dataclass
class Texture:
    """An image file on disk, resolved and checked on ingest."""

    path: Path
    name: str
    mime_type: str = ""
    data: bytes | None = None  # encoded bytes of an embedded image (path is then only a name)
    missing: bool = False  # not found on ingest (allow_missing): ``path`` is the authored path
    # KHR_texture_basisu: the KTX2 file the glTF carried (the texture itself is its PNG decode,
    # which USD and the stages read), written back as the extension's image on glTF export;
    # ktx2_fallback: the glTF also had a PNG/JPEG ``source`` for viewers without the extension
    ktx2: bytes | None = None
    ktx2_fallback: bool = False
    container: Path | None = None  # the file an embedded image came in (errors name it)
    # () -> encoded bytes: an image suture makes (``core.channels.Packed``), made on first use of
    # ``data`` (a stage that reads the model but not its textures never pays for it)
    make: Callable[[], bytes] | None = field(default=None, repr=False, compare=False)

    def read_bytes(self) -> bytes:
        """The encoded image file."""
        if self.missing:
            raise MissingFile(
                f"texture '{self.path}' was missing when the asset was read", self.path
            )
        return self.data if self.data is not None else read_input(self.path, "texture")


class _MadeOnUse:
    """``Texture.data``: the bytes it was given, else those its ``make`` makes (once)."""

    def __get__(self, tex: Texture | None, owner: type) -> bytes | None:
        if tex is None:
            return None
        data = tex.__dict__.get("_data")
        if data is None and tex.make is not None:
            data = tex.__dict__["_data"] = tex.make()
        return data

    def __set__(self, tex: Texture, value: bytes | None) -> None:
        tex.__dict__["_data"] = value


Texture.data = _MadeOnUse()  # type: ignore[assignment]  # after @dataclass: its __init__ sets it


@dataclass
class TextureRef:
    """A material's use of a texture."""

    texture: int
    uv_set: str = "st"
    sampler: Sampler = field(default_factory=Sampler)
    scale: float = 1.0  # normal scale or occlusion strength


@dataclass
class Material:
    """PBR metallic-roughness material."""

    name: str
    base_color_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic_factor: float = 1.0
    roughness_factor: float = 1.0
    emissive_factor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_color: TextureRef | None = None
    normal: TextureRef | None = None
    metallic_roughness: TextureRef | None = None
    occlusion: TextureRef | None = None
    emissive: TextureRef | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    extras: dict | None = None
    extensions: dict | None = None  # unknown glTF material extensions, passed through
    source_name: str = ""  # the source's name where ``name`` (a USD prim's) had to differ

    def texture_refs(self) -> dict[str, TextureRef]:
        """The texture slots that are set, by slot name."""
        slots = ("base_color", "normal", "metallic_roughness", "occlusion", "emissive")
        return {s: getattr(self, s) for s in slots if getattr(self, s) is not None}


@dataclass
class SkinWeights:
    """A mesh's binding to ``Asset.skins[skin]``: ``indices`` (V, k) into the skin's joint list and
    ``weights`` (V, k), one row per point, each row summing to 1 (k is 4 or 8)."""

    skin: int
    indices: np.ndarray
    weights: np.ndarray


@dataclass
class MorphTarget:
    """One blend shape: ``points`` (V, 3) offsets per point; ``normals`` per-corner offsets."""

    name: str
    points: np.ndarray
    normals: Indexed | None = None
    # UsdSkel inbetween shapes: (weight, (V, 3) point offsets), kept through USD (glTF has none)
    inbetweens: list[tuple[float, np.ndarray]] = field(default_factory=list)


@dataclass
class FaceSubset:
    """Triangles of a mesh drawn with another material than the mesh's own (a USD GeomSubset of
    the ``materialBind`` family): ``triangles`` are ascending indices into ``Mesh.triangles``."""

    name: str
    triangles: np.ndarray
    material: int = -1


@dataclass
class Mesh:
    """One triangle mesh with one material (``subsets`` draw some of its triangles with others)."""

    name: str
    points: np.ndarray
    triangles: np.ndarray
    uv_sets: dict[str, Indexed] = field(default_factory=dict)
    normals: Indexed | None = None
    colors: Indexed | None = None  # vertex colours (RGBA) multiplying the base colour (COLOR_0)
    # a USD displayColor/displayOpacity that a bound material overrides (its renderers draw the
    # material's colour): kept for USD, not drawn, exported or rendered
    display_colors: Indexed | None = None
    tangents: Indexed | None = None  # (n, 4) float32: xyz and the bitangent sign w (+1 or -1)
    material: int = -1
    node: int = -1
    path: str = ""
    attributes: dict[str, Indexed] = field(default_factory=dict)  # custom per-corner data
    extras: dict | None = None
    extensions: dict | None = None  # the glTF primitive's uninterpreted extensions, passed through
    group: str = ""  # meshes sharing a group were primitives of one glTF mesh
    source_faces: np.ndarray | None = (
        None  # USD face of each triangle, when the source had polygons
    )
    skin: SkinWeights | None = None
    morph_targets: list[MorphTarget] = field(default_factory=list)
    morph_weights: np.ndarray | None = None  # default weights, one per target
    instances: list[int] = field(default_factory=list)  # further nodes that show this mesh
    subsets: list[FaceSubset] = field(default_factory=list)  # disjoint, each of one material
    double_sided: bool = False  # USD's gprim doubleSided (glTF says it of the material)

    @property
    def corner_count(self) -> int:
        return int(self.triangles.shape[0]) * 3

    def triangle_materials(self) -> np.ndarray:
        """The material index (-1: none) each triangle is drawn with, int64 (T,)."""
        out = np.full(self.triangles.shape[0], self.material, dtype=np.int64)
        for s in self.subsets:
            out[s.triangles] = s.material
        return out

    def drawn_materials(self) -> set[int]:
        """The materials its triangles are drawn with: its own and its subsets' (-1 left out)."""
        return {self.material, *(s.material for s in self.subsets)} - {-1}

    def by_material(self) -> list[Mesh]:
        """The mesh itself when it draws one material; else one mesh per material, in the order
        of each material's first triangle, each with those triangles (in their order) and their
        corners' attributes. Points and per-point data (skin weights, morph offsets) are shared."""
        if not self.subsets:
            return [self]
        sources = self._part_sources()
        key = (
            tuple(map(id, sources)), tuple(self.uv_sets), tuple(self.attributes),
            self.material, tuple(k.material for k in self.subsets),
        )  # fmt: skip
        cached = self.__dict__.get("_parts")
        # the same objects each time: stages key meshes by them
        if cached is not None and cached[0] == key:
            return list(cached[2])
        parts = self._split()
        self.__dict__["_parts"] = (key, sources, parts)  # the sources kept: their ids stay theirs
        return list(parts)

    def _part_sources(self) -> list:
        """The objects ``by_material``'s parts are made of (a replaced array or set makes new parts)."""
        return [
            self.points, self.triangles, self.source_faces, self.normals, self.colors,
            self.tangents, self.skin, *(k.triangles for k in self.subsets),
            *self.uv_sets.values(), *self.attributes.values(), *self.morph_targets,
        ]  # fmt: skip

    def _split(self) -> list[Mesh]:
        materials = self.triangle_materials()
        kinds, first = np.unique(materials, return_index=True)
        if len(kinds) == 1:
            return [replace(self, material=int(kinds[0]), subsets=[])]
        parts = []
        for k in kinds[np.argsort(first)]:
            rows = np.flatnonzero(materials == k)
            parts.append(
                replace(
                    self,
                    triangles=self.triangles[rows],
                    uv_sets={n: _rows_of(uv, rows) for n, uv in self.uv_sets.items()},
                    normals=_rows_of(self.normals, rows),
                    colors=_rows_of(self.colors, rows),
                    tangents=_rows_of(self.tangents, rows),
                    attributes={n: _rows_of(a, rows) for n, a in self.attributes.items()},
                    morph_targets=[
                        replace(t, normals=_rows_of(t.normals, rows)) for t in self.morph_targets
                    ],
                    source_faces=None if self.source_faces is None else self.source_faces[rows],
                    material=int(k),
                    subsets=[],
                )
            )
        return parts


def _rows_of(a: Indexed | None, rows: np.ndarray) -> Indexed | None:
    """A per-corner attribute of the triangles ``rows`` (its values shared, not copied)."""
    return None if a is None else Indexed(a.values, a.indices.reshape(-1, 3)[rows].reshape(-1))


@dataclass
class Node:
    """A transform in the hierarchy; ``matrix`` is local, row-vector convention (USD)."""

    name: str
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    parent: int = -1
    path: str = ""
    extras: dict | None = None
    camera: int = -1  # index into Asset.cameras
    light: int = -1  # index into Asset.lights
    source_name: str = ""  # the source's name where ``name`` (a USD prim's) had to differ

    def trs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(translation, rotation quaternion xyzw, scale) of ``matrix`` (no shear assumed)."""
        return decompose(self.matrix)


@dataclass
class Skin:
    """A glTF skin: its joints (node indices, in the order ``SkinWeights.indices`` use) and each
    joint's inverse bind matrix (J, 4, 4), row-vector convention."""

    name: str
    joints: list[int]
    inverse_bind: np.ndarray
    skeleton: int = -1  # the node glTF names as the skeleton root, -1 when unset
    path: str = ""  # the UsdSkel Skeleton prim, once written


@dataclass
class Channel:
    """Keys of one animated property of one node.

    ``path`` is translation, rotation (xyzw quaternions), scale or weights (morph weights of the
    node's mesh). ``values`` is (K, n); for CUBICSPLINE (K, 3, n): in-tangent, value, out-tangent.
    """

    node: int
    path: str
    times: np.ndarray  # (K,) seconds, increasing
    values: np.ndarray
    interpolation: str = "LINEAR"  # STEP, LINEAR or CUBICSPLINE


@dataclass
class Animation:
    """One clip."""

    name: str
    channels: list[Channel] = field(default_factory=list)

    def time_range(self) -> tuple[float, float]:
        """(first, last) key time in seconds; (0, 0) without keys."""
        times = [c.times for c in self.channels if len(c.times)]
        if not times:
            return (0.0, 0.0)
        return (float(min(t[0] for t in times)), float(max(t[-1] for t in times)))


@dataclass
class Camera:
    """A glTF camera: perspective (yfov radians, aspect ratio) or orthographic (xmag, ymag)."""

    name: str
    type: str = "perspective"
    yfov: float = 0.8
    aspect_ratio: float | None = None
    xmag: float = 1.0
    ymag: float = 1.0
    znear: float = 0.01
    zfar: float | None = None  # None: infinite (perspective only)


@dataclass
class Light:
    """KHR_lights_punctual: point, spot or directional; cone angles in radians."""

    name: str
    type: str = "point"
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    range: float | None = None
    inner_cone_angle: float = 0.0
    outer_cone_angle: float = 0.7853981633974483


@dataclass
class Curves:
    """A glTF point or line primitive (mode 0 points, 1 lines, 2 line loop, 3 line strip): its
    vertices in drawing order (indices applied), as ``UsdGeomPoints`` or linear
    ``UsdGeomBasisCurves``. The stages, which work on triangles, leave them as they are."""

    name: str
    mode: int
    points: np.ndarray  # (V, 3) float64
    colors: np.ndarray | None = None  # (V, 3 or 4) float32, glTF COLOR_0
    material: int = -1
    node: int = -1
    path: str = ""


@dataclass
class PointInstancer:
    """EXT_mesh_gpu_instancing on ``node``: the meshes ``meshes`` (one glTF mesh's primitives)
    drawn once per row of translations (N, 3), rotations (N, 4 xyzw) and scales (N, 3), each in
    the node's space."""

    node: int
    meshes: list[int]
    translations: np.ndarray
    rotations: np.ndarray
    scales: np.ndarray
    path: str = ""


@dataclass
class Asset:
    """Everything suture knows about an asset."""

    name: str
    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)
    textures: list[Texture] = field(default_factory=list)
    nodes: list[Node] = field(default_factory=list)
    skins: list[Skin] = field(default_factory=list)
    animations: list[Animation] = field(default_factory=list)
    cameras: list[Camera] = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    instancers: list[PointInstancer] = field(default_factory=list)
    curves: list[Curves] = field(default_factory=list)  # point and line primitives
    meters_per_unit: float = 1.0
    up_axis: str = "Y"
    frames_per_second: float = 30.0  # USD timeCodesPerSecond; CUBICSPLINE keys are sampled at it
    warnings: list[str] = field(default_factory=list)
    extras: dict | None = None
    extensions: dict | None = None  # unknown top-level glTF extensions, passed through
    source: Path | None = None
    missing_libraries: list[str] = field(default_factory=list)  # named, not found (allow_missing)

    def base_color_meshes(
        self, uv_set: str, read_through: bool = False
    ) -> list[tuple[Mesh, TextureRef]]:
        """(mesh, its material's base-colour texture reference) of the meshes whose base colour is a
        texture and that carry the UV set ``uv_set`` (a mesh with material subsets whole: the
        seams stage sews its UV layout for its own material's texture); with ``read_through``,
        only those whose texture is read through that set."""
        out = []
        for m in self.meshes:
            ref = self.materials[m.material].base_color if m.material >= 0 else None
            if ref is not None and uv_set in m.uv_sets:
                if not read_through or ref.uv_set == uv_set:
                    out.append((m, ref))
        return out

    def placements(self, index: int) -> list[np.ndarray]:
        """World matrices of every placement of mesh ``index``: its node and its instances' nodes,
        or each row of the point instancer that draws it."""
        mesh = self.meshes[index]
        for inst in self.instancers:
            if index in inst.meshes:
                inner = np.eye(4)  # the mesh's transform inside the instancer's space
                n = mesh.node
                while n >= 0 and n != inst.node:
                    inner = inner @ self.nodes[n].matrix
                    n = self.nodes[n].parent
                outer = self.world_matrix(inst.node) if inst.node >= 0 else np.eye(4)
                rows = compose(inst.translations, inst.rotations, inst.scales)
                return [inner @ m @ outer for m in rows]
        return [self.world_matrix(n) if n >= 0 else np.eye(4) for n in [mesh.node, *mesh.instances]]

    def world_matrix(self, node: int) -> np.ndarray:
        """The node's transform to world space (row-vector convention)."""
        m = np.eye(4)
        while node >= 0:
            m = m @ self.nodes[node].matrix
            node = self.nodes[node].parent
        return m
