"""*Cages (thesis 4.2): many cages whose per-cage transformations T (MVC, GC or HC) are blended
C1 across their borders by join transformations J (Eqs. 10-20).

A binding stores, for every bound point, its smooth transformation S as sparse weights: a row
over the rig's (welded) cage vertices, plus, for Green coordinates, a row over the faces whose
scaled deformed normals enter T. Deforming is then two sparse products; coordinates are never
recomputed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from suture.pipeline.cages.coords import face_normals, green, harmonic, mean_value, stretch_factors
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.weld import weld

COORDS = ("mvc", "gc", "hc")


def smooth_step(x: np.ndarray) -> np.ndarray:
    """The thesis' f (Eq. 15): 0 below 0, 1 above 1, (sin(pi (x - 1/2)) + 1) / 2 between; f'(0) = f'(1) = 0."""
    x = np.clip(x, 0.0, 1.0)
    return 0.5 * np.sin(np.pi * (x - 0.5)) + 0.5


@dataclass
class Cage:
    name: str
    faces: np.ndarray  # (F, 3) rig vertex ids, outward
    coords: str = "mvc"
    h: float = 0.6
    parent: str | None = None  # the internal cage owning this cage's vertices (4.2.4)
    level: int = 0  # 0 for leaf cages
    file_ids: np.ndarray | None = (
        None  # rig vertex id of each point of the cage as its file lists them
    )

    @property
    def vertices(self) -> np.ndarray:
        return np.unique(self.faces)

    @property
    def points(self) -> np.ndarray:
        """Rig vertex ids in the cage file's point order (what posed points are matched against)."""
        return self.file_ids if self.file_ids is not None else self.vertices


@dataclass
class Coordinates:
    """One cage's coordinates of some points: weights over rig vertices, and over the cage's faces for GC."""

    vertex: np.ndarray  # (n, nv) dense over rig vertices
    face: np.ndarray | None  # (n, F) for GC
    faces: np.ndarray  # (F, 3) the faces ``face`` refers to


def _key(face) -> tuple:
    return tuple(sorted(int(x) for x in face))


class Rig:
    """A set of closed cages sharing vertices and border faces."""

    def __init__(self, vertices: np.ndarray, cages: list[Cage], coords: str = "mvc") -> None:
        if coords not in COORDS:
            raise UsageError(f"unknown coordinates '{coords}' (mvc, gc or hc)")
        self.vertices = np.asarray(vertices, float)
        self.coords = coords  # used for join cages
        self.all_cages = cages
        names = {c.parent for c in cages if c.parent is not None}
        self.cages = [c for c in cages if c.name not in names]  # leaf cages: they control the mesh
        self.internal_cages = [c for c in cages if c.name in names]
        self.by_name = {c.name: i for i, c in enumerate(self.cages)}
        self._check()
        self._topology()
        self._hierarchy()

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_meshes(
        cls,
        meshes: list[tuple[str, np.ndarray, np.ndarray]],
        coords: str = "mvc",
        per_cage: dict | None = None,
    ) -> Rig:
        """Cages from (name, points, triangles); leaf-cage vertices shared by position are one rig vertex.

        ``per_cage[name]["parent"]`` puts a cage under an internal cage (4.2.4). Internal cages (those
        named as parents) do not control the mesh; their vertices are never welded with others.
        """
        per_cage = per_cage or {}
        names = [n for n, _, _ in meshes]
        unknown = set(per_cage) - set(names)
        if unknown:
            raise UsageError(f"per-cage settings name unknown cages: {', '.join(sorted(unknown))}")
        parents = {n: per_cage.get(n, {}).get("parent") for n in names}
        for n, par in parents.items():
            if par is not None and par not in names:
                raise UsageError(f"cage {n}: parent '{par}' is not a cage")
        internal = {par for par in parents.values() if par is not None}
        leaf_pts = [np.asarray(p, float) for n, p, _ in meshes if n not in internal]
        if not leaf_pts:
            raise UsageError("the rig has no leaf cage")
        all_leaf = np.concatenate(leaf_pts)
        first, inverse = weld(all_leaf)
        vertices = [all_leaf[first]]
        count = len(first)
        cages = []
        offset = 0
        for name, pts, tri in meshes:
            opts = per_cage.get(name, {})
            if name in internal:
                ids = np.arange(count, count + len(pts), dtype=np.int64)
                vertices.append(np.asarray(pts, float))
                count += len(pts)
            else:
                ids = inverse[offset : offset + len(pts)].astype(np.int64)
                offset += len(pts)
            cages.append(
                Cage(
                    name=name,
                    faces=ids[np.asarray(tri)],
                    coords=opts.get("coords", coords),
                    h=float(opts.get("h", 0.6)),
                    parent=parents[name],
                    file_ids=ids,
                )
            )
        return cls(np.concatenate(vertices), cages, coords)

    @classmethod
    def load(cls, path, coords: str = "mvc", per_cage: dict | None = None) -> Rig:
        """Every mesh of a USD/OBJ/glTF file is a cage (its name is the cage's name), in world space."""
        from suture.pipeline import ingest

        asset = ingest.load(path)
        meshes = []
        for m in asset.meshes:
            w = asset.world_matrix(m.node) if m.node >= 0 else np.eye(4)
            meshes.append(
                (m.name, (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3], m.triangles)
            )
        return cls.from_meshes(meshes, coords, per_cage)

    def _check(self) -> None:
        import trimesh

        for c in self.all_cages:
            if c.coords not in COORDS:
                raise UsageError(f"cage {c.name}: unknown coordinates '{c.coords}'")
            if not 0 < c.h <= 1:
                raise UsageError(f"cage {c.name}: h must lie in (0, 1]")
            t = trimesh.Trimesh(self.vertices, c.faces, process=False)
            if not t.is_watertight:
                raise InputError(f"cage {c.name} is open or non-manifold")
            if t.volume <= 0:
                raise InputError(f"cage {c.name} has inward faces (negative volume)")

    def _hierarchy(self) -> None:
        """Levels, ownership and the checks of 4.2.4: a DAG, one parent per cage vertex."""
        by = {c.name: c for c in self.all_cages}
        for c in self.all_cages:
            seen, cur = {c.name}, c.parent
            while cur is not None:
                if cur in seen:
                    raise InputError(f"the cage hierarchy has a cycle through {cur}")
                seen.add(cur)
                cur = by[cur].parent
        owner: dict[int, str] = {}
        for c in self.all_cages:
            if c.parent is None:
                continue
            if by[c.parent].coords == "hc":
                raise UsageError(
                    f"cage {c.parent}: an internal cage with HC needs the lambda-displacement scheme (not implemented yet); use mvc or gc"
                )
            for v in c.points:
                prev = owner.setdefault(int(v), c.parent)
                if prev != c.parent:
                    raise InputError(
                        f"cage vertex {int(v)} of {c.name} has two parents ({prev} and {c.parent})"
                    )

        def depth(c: Cage) -> int:
            kids = [k for k in self.all_cages if k.parent == c.name]
            return 1 + max(depth(k) for k in kids) if kids else 0

        for c in self.all_cages:
            c.level = depth(c)
        self.owned: dict[str, tuple[np.ndarray, Coordinates]] = {}
        for p in self.internal_cages:
            ids = np.unique(
                np.concatenate([c.points for c in self.all_cages if c.parent == p.name])
            )
            self.owned[p.name] = (ids, self._coords(p.faces, p.coords, self.vertices[ids]))

    def pose(self) -> Pose:
        """An editable pose of the rig: cages are moved in turn, changes propagate downward only."""
        return Pose(self)

    def _solid(self, cage: Cage):
        import manifold3d

        mesh = manifold3d.Mesh(
            vert_properties=self.vertices.astype(np.float32), tri_verts=cage.faces.astype(np.uint32)
        )
        solid = manifold3d.Manifold(mesh)
        if solid.status() != manifold3d.Error.NoError:
            raise InputError(
                f"cage {cage.name} is not a valid solid ({solid.status().name}): open, non-manifold or self-intersecting"
            )
        return solid

    def _check_overlaps(self) -> None:
        """Leaf cages may touch but not overlap (manifold3d intersection volume), and where they touch
        they must share identical faces."""
        from suture.pipeline.cages.coords import closest_on_surface

        solids = [self._solid(c) for c in self.cages]
        size = float(np.ptp(self.vertices, axis=0).max()) or 1.0
        boxes = [
            (self.vertices[c.vertices].min(0), self.vertices[c.vertices].max(0)) for c in self.cages
        ]
        for i in range(len(self.cages)):
            for j in range(i + 1, len(self.cages)):
                (lo_i, hi_i), (lo_j, hi_j) = boxes[i], boxes[j]
                if np.any(lo_i > hi_j + 1e-9 * size) or np.any(lo_j > hi_i + 1e-9 * size):
                    continue
                common = (solids[i] ^ solids[j]).volume()
                if common > 1e-9 * size**3:
                    raise InputError(
                        f"leaf cages {self.cages[i].name} and {self.cages[j].name} overlap (common volume {common:.3g})"
                    )
                mine = {_key(f) for f in self.cages[i].faces}
                theirs = {_key(f) for f in self.cages[j].faces}
                for a, b, fa in ((i, j, mine - theirs), (j, i, theirs - mine)):
                    if not fa:
                        continue
                    tri = np.array(sorted(fa))
                    centers = self.vertices[tri].mean(axis=1)
                    f, bary = closest_on_surface(self.vertices, self.cages[b].faces, centers)
                    q = np.einsum("nk,nkd->nd", bary, self.vertices[self.cages[b].faces[f]])
                    if (np.linalg.norm(q - centers, axis=1) <= 1e-9 * size).any():
                        raise InputError(
                            f"border faces of cages {self.cages[a].name} and {self.cages[b].name} do not match exactly "
                            "(touching cages must share their border triangles)"
                        )

    def _topology(self) -> None:
        self._check_overlaps()
        owner: dict[tuple, list[int]] = {}
        for i, c in enumerate(self.cages):
            for f in c.faces:
                owner.setdefault(_key(f), []).append(i)
        for k, cs in owner.items():
            if len(cs) > 2:
                raise InputError(
                    f"face {k} is shared by more than two cages ({', '.join(self.cages[i].name for i in cs)})"
                )
        self.shared = {k: cs for k, cs in owner.items() if len(cs) == 2}
        self.border: dict[tuple[int, int], set[int]] = {}  # B(ci, cj): vertices of shared faces
        for k, (a, b) in self.shared.items():
            for pair in ((a, b), (b, a)):
                self.border.setdefault(pair, set()).update(k)
        self.boundary = [
            sorted(set().union(*[v for (a, _), v in self.border.items() if a == i]))
            if any(a == i for a, _ in self.border)
            else []
            for i in range(len(self.cages))
        ]
        self.adjacent = [
            sorted({b for (a, b) in self.border if a == i}) for i in range(len(self.cages))
        ]
        self._join: dict[int, tuple[list[int], np.ndarray, bool]] = {}

    def join_cage(self, v: int) -> tuple[list[int], np.ndarray, bool]:
        """(cages incident at v, faces of their union, whether v is interior to it)."""
        if v not in self._join:
            cs = [i for i, c in enumerate(self.cages) if v in set(c.faces.ravel())]
            faces = [
                f
                for i in cs
                for f in self.cages[i].faces
                if not (_key(f) in self.shared and set(self.shared[_key(f)]) <= set(cs))
            ]
            faces = np.asarray(faces, dtype=np.int64)
            interior = v not in set(faces.ravel())
            self._join[v] = (cs, faces, interior)
        return self._join[v]

    # --- coordinates ------------------------------------------------------------------
    def _coords(self, faces: np.ndarray, kind: str, points: np.ndarray) -> Coordinates:
        nv = len(self.vertices)
        ids = np.unique(faces)
        local = np.searchsorted(ids, faces).astype(np.int32)
        vert = np.zeros((len(points), nv))
        if kind == "gc":
            phi, psi = green(self.vertices[ids], local, points)
            vert[:, ids] = phi
            return Coordinates(vertex=vert, face=psi, faces=faces)
        if kind == "hc":
            vert[:, ids] = harmonic(self.vertices[ids], local).lookup(points)
        else:
            vert[:, ids] = mean_value(self.vertices[ids], local, points)
        return Coordinates(vertex=vert, face=None, faces=faces)

    def _distance_coords(self, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
        """w_jc for Eq. 16: MVC when the join cage is convex, HC otherwise."""
        import trimesh

        ids = np.unique(faces)
        mesh = trimesh.Trimesh(self.vertices[ids], np.searchsorted(ids, faces), process=False)
        convex = abs(mesh.convex_hull.volume - mesh.volume) <= 1e-9 * max(
            mesh.convex_hull.volume, 1e-30
        )
        return self._coords(faces, "mvc" if convex else "hc", points).vertex

    def leaf_of(self, points: np.ndarray) -> np.ndarray:
        """Index of the cage containing each point (-1 outside every cage)."""
        import trimesh

        out = np.full(len(points), -1, dtype=np.int64)
        for i, c in enumerate(self.cages):
            free = out < 0
            if not free.any():
                break
            t = trimesh.Trimesh(self.vertices, c.faces, process=False)
            inside = t.contains(points[free])
            # points on a cage's surface count as inside it
            from suture.pipeline.cages.coords import closest_on_surface

            f, bary = closest_on_surface(self.vertices, c.faces, points[free])
            q = np.einsum("nk,nkd->nd", bary, self.vertices[c.faces[f]])
            on = np.linalg.norm(q - points[free], axis=1) <= 1e-9 * max(
                np.ptp(self.vertices, axis=0).max(), 1e-30
            )
            sel = np.nonzero(free)[0][inside | on]
            out[sel] = i
        return out

    def bind(self, points: np.ndarray) -> Binding:
        """The smooth transformation S (Eq. 10) of every point, as sparse weights."""
        points = np.asarray(points, float)
        leaf = self.leaf_of(points)
        if (leaf < 0).any():
            bad = np.nonzero(leaf < 0)[0]
            raise InputError(
                f"{len(bad)} points lie outside every cage (first indices {', '.join(map(str, bad[:5]))})"
            )
        nv = len(self.vertices)
        A = np.zeros((len(points), nv))
        gc_faces: list[np.ndarray] = []
        gc_blocks: list[
            tuple[np.ndarray, np.ndarray, int]
        ] = []  # (rows, weights (n, F), face offset)
        b_all = np.ones(len(points))

        def add_face_terms(rows, weights, faces):
            offset = sum(len(f) for f in gc_faces)
            gc_faces.append(faces)
            gc_blocks.append((rows, weights, offset))

        for ci, cage in enumerate(self.cages):
            rows = np.nonzero(leaf == ci)[0]
            if not len(rows):
                continue
            p = points[rows]
            T = self._coords(cage.faces, cage.coords, p)
            boundary = self.boundary[ci]
            if not boundary:
                A[rows] += T.vertex
                if T.face is not None:
                    add_face_terms(rows, T.face, T.faces)
                continue
            # b (Eq. 20): product over adjacent cages of 1 - sum of w_ci over the border's vertices.
            prod = np.ones(len(rows))
            for cj in self.adjacent[ci]:
                bv = sorted(self.border[(ci, cj)])
                prod *= 1.0 - self._coords(
                    cage.faces, "mvc" if cage.coords == "gc" else cage.coords, p
                ).vertex[:, bv].sum(axis=1)
            b = smooth_step(prod / cage.h)
            b_all[rows] = b
            # J (Eq. 11): normalized W(v, p) = Omega * I over the boundary vertices, times L_v(p).
            Ws, Ls = [], []
            for v in boundary:
                W = self._weight(v, p)
                L = self._transform_L(v, p, W)
                Ws.append(W)
                Ls.append(L)
            Wm = np.stack(Ws, axis=1)
            total = Wm.sum(axis=1, keepdims=True)
            Wn = np.divide(Wm, total, out=np.full_like(Wm, 1.0 / Wm.shape[1]), where=total > 0)
            A[rows] += b[:, None] * T.vertex
            if T.face is not None:
                add_face_terms(rows, b[:, None] * T.face, T.faces)
            for k, (Lv, Lf, Lfaces) in enumerate(Ls):
                scale = ((1 - b) * Wn[:, k])[:, None]
                A[rows] += scale * Lv
                if Lf is not None:
                    add_face_terms(rows, scale * Lf, Lfaces)
        faces = np.concatenate(gc_faces) if gc_faces else np.zeros((0, 3), np.int64)
        B = np.zeros((len(points), len(faces)))
        for rows, w, off in gc_blocks:
            B[rows, off : off + w.shape[1]] += w
        return Binding(
            rig=self,
            A=csr_matrix(np.where(np.abs(A) > 1e-15, A, 0.0)),
            B=csr_matrix(np.where(np.abs(B) > 1e-15, B, 0.0)),
            faces=faces,
            b=b_all,
            leaf=leaf,
        )

    def _omega(self, v: int, p: np.ndarray) -> np.ndarray:
        """Vertex influence (Eq. 15) of boundary vertex v at points p (0 outside jc(v))."""
        cs, faces, _ = self.join_cage(v)
        far = np.array([v not in f for f in faces])
        w = self._distance_coords(faces, np.vstack([p, self.vertices[v][None]]))
        d = 1.0 - w[:, faces[far]].sum(axis=2)  # (n + 1, |F|) Eq. 16
        ratio = np.divide(
            d[:-1], d[-1][None, :], out=np.zeros_like(d[:-1]), where=d[-1][None, :] > 1e-15
        )
        om = np.prod(smooth_step(ratio), axis=1)
        return om

    def _weight(self, v: int, p: np.ndarray) -> np.ndarray:
        """W(v, p) = Omega(v, p) I(v, p) (Eqs. 14, 17), not yet normalized."""
        cs, faces, _ = self.join_cage(v)
        W = self._omega(v, p)
        inside_sets = set(cs)
        for u in self.boundary_vertices_of(cs):
            if u == v:
                continue
            ucs, _, u_interior = self.join_cage(u)
            if not u_interior or not set(ucs) <= inside_sets:
                continue
            om_p = self._omega(u, p)
            om_v = self._omega(u, self.vertices[v][None])[0]
            if om_v >= 1.0:
                continue
            W = W * smooth_step((1.0 - om_p) / (1.0 - om_v))
        return W

    def boundary_vertices_of(self, cages: list[int]) -> list[int]:
        return sorted(set().union(*[set(self.boundary[c]) for c in cages]))

    def _transform_L(self, v: int, p: np.ndarray, W: np.ndarray):
        """L_v (Eqs. 18, 19) as coordinates: (vertex rows, face rows or None, faces)."""
        _, faces, interior = self.join_cage(v)
        T = self._coords(faces, self.coords, p)
        if not interior:
            return T.vertex, T.face, T.faces
        Tv = self._coords(faces, self.coords, self.vertices[v][None])
        vert = T.vertex - W[:, None] * Tv.vertex
        vert[:, v] += W
        face = None if T.face is None else T.face - W[:, None] * Tv.face
        return vert, face, T.faces


@dataclass
class Binding:
    """Everything deformation needs: S(p) = A v' + B (s n') over the recorded GC faces."""

    rig: Rig
    A: csr_matrix
    B: csr_matrix
    faces: np.ndarray
    b: np.ndarray  # the boundary weight of each point (the influence map of Fig. 50)
    leaf: np.ndarray = field(repr=False)

    def deform(self, posed: dict[str, np.ndarray]) -> np.ndarray:
        """Points under posed cages ({cage name: its points in the cage file's vertex order}); unlisted cages stay at rest."""
        rig = self.rig
        v = rig.vertices.copy()
        set_by = np.full(len(v), -1)
        for name, pts in posed.items():
            if name not in rig.by_name:
                raise UsageError(
                    f"unknown cage '{name}' (cages: {', '.join(c.name for c in rig.cages)})"
                )
            c = rig.cages[rig.by_name[name]]
            ids = c.points
            pts = np.asarray(pts, float)
            if pts.shape != (len(ids), 3):
                raise UsageError(
                    f"cage {name}: {len(pts)} posed points for {len(ids)} cage vertices"
                )
            clash = (set_by[ids] >= 0) & np.any(np.abs(v[ids] - pts) > 1e-9, axis=1)
            if clash.any():
                raise UsageError(
                    f"cage {name} and cage {rig.cages[set_by[ids][clash][0]].name} disagree on a shared vertex"
                )
            v[ids] = pts
            set_by[ids] = rig.by_name[name]
        out = self.A @ v
        if len(self.faces):
            n = face_normals(v, self.faces) * stretch_factors(rig.vertices, v, self.faces)[:, None]
            out = out + self.B @ n
        return out


class Pose:
    """Cage positions of a multi-level rig (4.2.4).

    ``move(cage, points)`` sets a cage's points where the user put them, in the current configuration;
    the displacement from where the cage's parent carries them is kept, so a later move of the parent
    carries the edited points along (v'' = T'_parent(v) + U(v)). Changes propagate downward only.
    Internal cages' coordinates of the points they own are computed once, at rig construction.
    """

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.offset = np.zeros_like(rig.vertices)  # the user's displacement U of every rig vertex

    def positions(self) -> np.ndarray:
        """Current positions of every rig vertex (parents first, then the points they own)."""
        rig = self.rig
        v = rig.vertices + self.offset
        for cage in sorted(rig.internal_cages, key=lambda c: -c.level):
            ids, coords = rig.owned[cage.name]
            carried = coords.vertex @ v
            if coords.face is not None:
                from suture.pipeline.cages.coords import face_normals, stretch_factors

                n = (
                    face_normals(v, coords.faces)
                    * stretch_factors(rig.vertices, v, coords.faces)[:, None]
                )
                carried = carried + coords.face @ n
            v[ids] = carried + self.offset[ids]
        return v

    def move(self, name: str, points: np.ndarray) -> None:
        by = {c.name: c for c in self.rig.all_cages}
        if name not in by:
            raise UsageError(f"unknown cage '{name}'")
        ids = by[name].points
        points = np.asarray(points, float)
        if points.shape != (len(ids), 3):
            raise UsageError(f"cage {name}: {len(points)} points for {len(ids)} cage points")
        current = self.positions()
        self.offset[ids] += points - current[ids]

    def leaf_points(self) -> dict[str, np.ndarray]:
        """Leaf cages' current points, as ``Binding.deform`` takes them."""
        v = self.positions()
        return {c.name: v[c.points] for c in self.rig.cages}
