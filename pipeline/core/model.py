"""The in-memory asset model every stage reads and writes.

Plain dataclasses over numpy arrays, in the spirit of trimesh:

* ``Mesh.points`` are welded by position (float64 or float32, shape (V, 3)),
  ``Mesh.triangles`` index them (int32, shape (T, 3)), so 3D adjacency is exact.
* Every per-corner attribute (UV sets, normals, colors) is an ``Indexed``
  array: ``values[indices]`` gives one row per corner, corner ``3 * t + k``
  being corner ``k`` of triangle ``t``. A UV seam is exactly an edge whose two
  faces disagree in UV.
* UVs use the USD ``st`` convention (v up); glTF's (v down) is flipped on the
  way in and out. UV values are float64 so that the flip is exact and a glTF
  round trip returns every float32 UV bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import MissingFile
from suture.pipeline.core.files import read_input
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

    def read_bytes(self) -> bytes:
        """The encoded image file."""
        if self.missing:
            raise MissingFile(
                f"texture '{self.path}' was missing when the asset was read", self.path
            )
        return self.data if self.data is not None else read_input(self.path, "texture")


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

    def texture_refs(self) -> dict[str, TextureRef]:
        """The texture slots that are set, by slot name."""
        slots = ("base_color", "normal", "metallic_roughness", "occlusion", "emissive")
        return {s: getattr(self, s) for s in slots if getattr(self, s) is not None}


@dataclass
class Mesh:
    """One triangle mesh with one material."""

    name: str
    points: np.ndarray
    triangles: np.ndarray
    uv_sets: dict[str, Indexed] = field(default_factory=dict)
    normals: Indexed | None = None
    colors: Indexed | None = None
    material: int = -1
    node: int = -1
    path: str = ""
    attributes: dict[str, Indexed] = field(default_factory=dict)  # custom per-corner data
    extras: dict | None = None
    group: str = ""  # meshes sharing a group were primitives of one glTF mesh
    source_faces: np.ndarray | None = (
        None  # USD face of each triangle, when the source had polygons
    )

    @property
    def corner_count(self) -> int:
        return int(self.triangles.shape[0]) * 3


@dataclass
class Node:
    """A transform in the hierarchy; ``matrix`` is local, row-vector convention (USD)."""

    name: str
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    parent: int = -1
    path: str = ""
    extras: dict | None = None


@dataclass
class Asset:
    """Everything suture knows about an asset."""

    name: str
    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)
    textures: list[Texture] = field(default_factory=list)
    nodes: list[Node] = field(default_factory=list)
    meters_per_unit: float = 1.0
    up_axis: str = "Y"
    warnings: list[str] = field(default_factory=list)
    extras: dict | None = None
    extensions: dict | None = None  # unknown top-level glTF extensions, passed through
    source: Path | None = None

    def base_color_meshes(self, uv_set: str) -> list[tuple[Mesh, TextureRef]]:
        """(mesh, its material's base-colour texture reference) of the meshes whose base colour is a
        texture and that carry the UV set ``uv_set``."""
        out = []
        for m in self.meshes:
            ref = self.materials[m.material].base_color if m.material >= 0 else None
            if ref is not None and uv_set in m.uv_sets:
                out.append((m, ref))
        return out

    def world_matrix(self, node: int) -> np.ndarray:
        """The node's transform to world space (row-vector convention)."""
        m = np.eye(4)
        while node >= 0:
            m = m @ self.nodes[node].matrix
            node = self.nodes[node].parent
        return m
