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
from suture import _native
from suture.pipeline import ingest
from suture.pipeline.cages.coords import (
    ScaledNormals,
    closest_on_surface,
    green,
    harmonic,
    mean_value,
)
from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.weld import weld

COORDS = ("mvc", "gc", "hc")


def smooth_step(x: np.ndarray) -> np.ndarray:
    """The thesis' f (Eq. 15): 0 below 0, 1 above 1, (sin(pi (x - 1/2)) + 1) / 2 between; f'(0) = f'(1) = 0."""
    y = np.clip(x, 0.0, 1.0)
    y -= 0.5
    y *= np.pi
    np.sin(y, out=y)
    y *= 0.5
    y += 0.5
    return y


@dataclass
class Cage:
    name: str
    faces: np.ndarray  # (F, 3) rig vertex ids, outward
    coords: str = "mvc"
    h: float = 0.6
    parent: str | None = None  # the internal cage owning this cage's vertices (4.2.4)
    borders: dict = field(default_factory=dict)  # h of single borders: {adjacent cage name: h}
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
    """One cage's coordinates of some points: weights over its rig vertices ``ids``, and over its faces for GC."""

    ids: np.ndarray  # (k,) rig vertex ids, sorted
    vertex: np.ndarray  # (n, k)
    face: np.ndarray | None  # (n, F) for GC
    faces: np.ndarray  # (F, 3) the faces ``face`` refers to


def _key(face) -> tuple:
    return tuple(sorted(int(x) for x in face))


class Rig:
    """A set of closed cages sharing vertices and border faces."""

    def __init__(
        self, vertices: np.ndarray, cages: list[Cage], coords: str = "mvc", distance: str = "auto"
    ) -> None:
        if coords not in COORDS:
            raise UsageError(f"unknown coordinates '{coords}' (mvc, gc or hc)")
        if distance not in ("auto", "mvc", "hc"):
            raise UsageError(f"unknown distance coordinates '{distance}' (auto, mvc or hc)")
        self.distance = distance  # Eq. 16's d: auto = MVC for convex join cages, HC otherwise
        self.vertices = np.asarray(vertices, float)
        self.coords = coords  # used for join cages
        self.all_cages = cages
        names = {c.parent for c in cages if c.parent is not None}
        self.cages = [c for c in cages if c.name not in names]  # leaf cages: they control the mesh
        self.internal_cages = [c for c in cages if c.name in names]
        self.by_name = {c.name: i for i, c in enumerate(self.cages)}
        self._hc: dict = {}  # harmonic solves per cage, by its faces
        self._dist_kind: dict = {}
        self._vertex_coords: dict = {}
        self._omega_v: dict = {}
        self._faces: tuple | None = None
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
        distance: str = "auto",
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
                    borders={str(k): float(x) for k, x in opts.get("borders", {}).items()},
                    parent=parents[name],
                    file_ids=ids,
                )
            )
        return cls(np.concatenate(vertices), cages, coords, distance)

    @classmethod
    def load(
        cls,
        path,
        coords: str = "mvc",
        per_cage: dict | None = None,
        distance: str = "auto",
        read: ingest.ReadOptions = ingest.ReadOptions(),
    ) -> Rig:
        """Every mesh of a USD/OBJ/glTF file is a cage (its name is the cage's name), in world
        space; ``read``: how the file is read."""
        asset = ingest.load(path, read)
        meshes = []
        for m in asset.meshes:
            w = asset.world_matrix(m.node) if m.node >= 0 else np.eye(4)
            meshes.append(
                (m.name, (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3], m.triangles)
            )
        try:
            return cls.from_meshes(meshes, coords, per_cage, distance)
        except InputError as e:  # a property of the cages file: name it
            if e.path is None:
                raise InputError(e.problem, path) from None
            raise

    def _check(self) -> None:
        import trimesh  # deferred: building or checking a rig needs it, a stored binding's deform not

        for c in self.all_cages:
            if c.coords not in COORDS:
                raise UsageError(f"cage {c.name}: unknown coordinates '{c.coords}'")
            if not 0 < c.h <= 1:
                raise UsageError(f"cage {c.name}: h must lie in (0, 1]")
            for other, h in c.borders.items():
                if not 0 < h <= 1:
                    raise UsageError(
                        f"cage {c.name}: h of the border with {other} must lie in (0, 1]"
                    )
            t = trimesh.Trimesh(self.vertices, c.faces, process=False)
            if not t.is_watertight:
                raise InputError(f"cage {c.name} is open or non-manifold")
            if t.volume <= 0:
                raise InputError(f"cage {c.name} has inward faces (negative volume)")

    def _hierarchy(self) -> None:
        """Levels, ownership and the checks of 4.2.4: a DAG, one parent per cage vertex."""
        import trimesh  # deferred, as in _check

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
            if p.coords == "hc":  # defined inside only: what the cage owns must lie in it at rest
                t = trimesh.Trimesh(self.vertices, p.faces, process=False)
                out = ids[~t.contains(self.vertices[ids])]
                if len(out):
                    raise InputError(
                        f"cage {p.name} uses HC, defined inside only, but {len(out)} of the cage vertices it owns "
                        f"lie outside it (first rig vertex {int(out[0])})"
                    )
            self.owned[p.name] = (ids, self._coords(p.faces, p.coords, self.vertices[ids]))

    def pose(self) -> Pose:
        """An editable pose of the rig: cages are moved in turn, changes propagate downward only."""
        return Pose(self)

    def _solid(self, cage: Cage):
        import manifold3d  # deferred, as trimesh in _check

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
        for i, c in enumerate(self.cages):
            near = {self.cages[j].name: j for j in self.adjacent[i]}
            for other, h in c.borders.items():
                if other not in near:
                    raise UsageError(
                        f"cage {c.name}: a border h is set for {other}, which is not adjacent"
                    )
                theirs = self.cages[near[other]].borders.get(c.name)
                if theirs is not None and theirs != h:
                    raise UsageError(
                        f"cages {c.name} and {other} set different h for their border ({h} and {theirs})"
                    )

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
    def _coords(
        self, faces: np.ndarray, kind: str, points: np.ndarray, cage_at: np.ndarray | None = None
    ) -> Coordinates:
        """Coordinates of ``points`` in the cage ``faces``, at rest or with its vertices at
        ``cage_at`` (all rig vertices; MVC and GC only, HC is solved at rest)."""
        ids = np.unique(faces)
        local = np.searchsorted(ids, faces).astype(np.int32)
        at = self.vertices if cage_at is None else cage_at
        if kind == "gc":
            phi, psi = green(at[ids], local, points)
            return Coordinates(ids=ids, vertex=phi, face=psi, faces=faces)
        if kind == "hc":
            key = _faces_key(faces)
            if key not in self._hc:
                self._hc[key] = harmonic(self.vertices[ids], local)
            return Coordinates(ids=ids, vertex=self._hc[key].lookup(points), face=None, faces=faces)
        return Coordinates(
            ids=ids, vertex=mean_value(at[ids], local, points), face=None, faces=faces
        )

    def _distance_kind(self, v: int) -> str:
        """d of Eq. 16 uses MVC when the join cage jc(v) is convex, HC otherwise."""
        import trimesh  # deferred, as in _check

        if self.distance != "auto":
            return self.distance
        cs, faces, _ = self.join_cage(v)
        key = tuple(cs)
        if key not in self._dist_kind:
            ids = np.unique(faces)
            mesh = trimesh.Trimesh(self.vertices[ids], np.searchsorted(ids, faces), process=False)
            hull = mesh.convex_hull.volume
            convex = abs(hull - mesh.volume) <= 1e-9 * max(hull, 1e-30)
            self._dist_kind[key] = "mvc" if convex else "hc"
        return self._dist_kind[key]

    def _at_vertex(self, v: int, what: str) -> Coordinates:
        """Coordinates of cage vertex v itself w.r.t. its join cage (for Eqs. 16 and 19), cached."""
        key = (v, what)
        if key not in self._vertex_coords:
            _, faces, _ = self.join_cage(v)
            kind = self._distance_kind(v) if what == "dist" else self.coords
            self._vertex_coords[key] = self._coords(faces, kind, self.vertices[v][None])
        return self._vertex_coords[key]

    def leaf_of(self, points: np.ndarray) -> np.ndarray:
        """Index of the cage containing each point (-1 outside every cage); points on a cage's
        surface count as inside it."""
        import trimesh  # deferred, as in _check

        out = np.full(len(points), -1, dtype=np.int64)
        meshes = [trimesh.Trimesh(self.vertices, c.faces, process=False) for c in self.cages]
        for i, t in enumerate(meshes):
            free = np.flatnonzero(out < 0)
            if not len(free):
                break
            lo, hi = (
                self.vertices[self.cages[i].vertices].min(0),
                self.vertices[self.cages[i].vertices].max(0),
            )
            box = free[np.all((points[free] >= lo) & (points[free] <= hi), axis=1)]
            out[box[t.contains(points[box])]] = i
        # What the ray test leaves (points on a surface, where it is ambiguous): the closest point.
        tol = 1e-9 * max(np.ptp(self.vertices, axis=0).max(), 1e-30)
        for i, c in enumerate(self.cages):
            free = np.flatnonzero(out < 0)
            if not len(free):
                break
            lo, hi = self.vertices[c.vertices].min(0) - tol, self.vertices[c.vertices].max(0) + tol
            box = free[np.all((points[free] >= lo) & (points[free] <= hi), axis=1)]
            if not len(box):
                continue
            f, bary = closest_on_surface(self.vertices, c.faces, points[box])
            q = np.einsum("nk,nkd->nd", bary, self.vertices[c.faces[f]])
            out[box[np.linalg.norm(q - points[box], axis=1) <= tol]] = i
        return out

    def border_h(self, ci: int, cj: int) -> float | None:
        """The h set for the border between cages ci and cj, on either side (None: the cage's h)."""
        a, b = self.cages[ci], self.cages[cj]
        return a.borders.get(b.name, b.borders.get(a.name))

    def bind(self, points: np.ndarray, progress=None) -> Binding:
        """The smooth transformation S (Eq. 10) of every point, as sparse weights; ``progress(i, n,
        cage name)`` is called before each cage."""
        points = np.asarray(points, float)
        leaf = self.leaf_of(points)
        if (leaf < 0).any():
            bad = np.nonzero(leaf < 0)[0]
            raise InputError(
                f"{len(bad)} points lie outside every cage (first indices {', '.join(map(str, bad[:5]))})"
            )
        faces, column = self._face_columns()
        blocks: list[WeightBlock] = []
        b_all = np.ones(len(points))
        for ci, cage in enumerate(self.cages):
            if progress:
                progress(ci, len(self.cages), cage.name)
            rows = np.nonzero(leaf == ci)[0]
            if not len(rows):
                continue
            block = _Block(self, ci, column)
            memo = _Memo(self, points[rows])
            T = memo.coords(("cage", ci), cage.faces, cage.coords)
            b = self._boundary_weight(ci, memo)
            b_all[rows] = b
            block.add(len(rows), None, b, T)
            blend = np.nonzero(b < 1.0)[0]
            if len(blend):
                self._join_terms(
                    ci, _Memo(self, points[rows[blend]]), block, len(rows), blend, b[blend]
                )
            blocks += block.weights(rows, b)
        return Binding(rig=self, blocks=blocks, faces=faces, b=b_all, leaf=leaf)

    def _face_columns(self) -> tuple[np.ndarray, dict]:
        """Every oriented leaf-cage face once: GC face terms of T and of join cages share columns."""
        if self._faces is None:
            column: dict[tuple, int] = {}
            for c in self.cages:
                for f in c.faces:
                    column.setdefault(_oriented(f), len(column))
            faces = np.array(list(column), dtype=np.int64).reshape(-1, 3)
            self._faces = (faces, column)
        return self._faces

    def _boundary_weight(self, ci: int, memo: _Memo) -> np.ndarray:
        """b (Eq. 20): f_h of the product over adjacent cages of 1 - sum of w_ci over the border's
        vertices; a border with its own h contributes its factor through its own f_h."""
        cage = self.cages[ci]
        n = len(memo.points)
        if not self.boundary[ci]:
            return np.ones(n)
        kind = "mvc" if cage.coords == "gc" else cage.coords
        w = memo.coords(("cage", ci), cage.faces, kind)
        default, b = np.ones(n), np.ones(n)
        any_default = False
        for cj in self.adjacent[ci]:
            cols = np.searchsorted(w.ids, sorted(self.border[(ci, cj)]))
            factor = 1.0 - w.vertex[:, cols].sum(axis=1)
            h = self.border_h(ci, cj)
            if h is None:
                default *= factor
                any_default = True
            else:
                b *= smooth_step(factor / h)
        return b * smooth_step(default / cage.h) if any_default else b

    def _join_terms(self, ci, memo, block, n, rows, b) -> None:
        """(1 - b) J (Eq. 11) with J = sum_v normalized W(v, p) L_v(p), for points where b < 1."""
        Ws = [self._weight(v, memo) for v in self.boundary[ci]]
        Wm = np.stack(Ws, axis=1)
        total = Wm.sum(axis=1, keepdims=True)
        Wn = np.divide(Wm, total, out=np.full_like(Wm, 1.0 / Wm.shape[1]), where=total > 0)
        per_join: dict[tuple, list] = {}  # vertices sharing a join cage share T_jc: add it once
        for k, v in enumerate(self.boundary[ci]):
            cs, faces, interior = self.join_cage(v)
            scale = (1.0 - b) * Wn[:, k]
            entry = per_join.setdefault(tuple(cs), [faces, 0.0])
            entry[1] = entry[1] + scale
            if interior:
                # Eq. 19: L_v(p) = T_jc(p) - W (T_jc(v) - v); T_jc(v) is a constant row.
                block.add(n, rows, -scale * Ws[k], self._at_vertex(v, "join"), broadcast=True)
                block.add_vertex(rows, scale * Ws[k], v)
        for cs, (faces, scale) in per_join.items():
            block.add(n, rows, scale, memo.coords(("join", cs), faces, self.coords))

    def _omega(self, v: int, memo: _Memo) -> np.ndarray:
        """Vertex influence (Eq. 15) of boundary vertex v at the memo's points (0 outside jc(v))."""
        key = ("omega", v)
        if key in memo.cache:
            return memo.cache[key]
        cs, faces, _ = self.join_cage(v)
        far = ~(faces == v).any(axis=1)
        kind = self._distance_kind(v)
        w = memo.coords(("join", tuple(cs)), faces, kind)  # shared with L_v when the kinds agree
        wv = self._at_vertex(v, "dist")
        cols = np.searchsorted(w.ids, faces[far])
        incidence = np.zeros((len(w.ids), len(cols)))
        np.add.at(incidence, (cols.ravel(), np.repeat(np.arange(len(cols)), 3)), 1.0)
        d = 1.0 - w.vertex @ incidence  # (n, |F|) Eq. 16: 1 - sum of w over each far face
        dv = 1.0 - wv.vertex[0] @ incidence
        ratio = np.divide(d, dv[None, :], out=np.zeros_like(d), where=dv[None, :] > 1e-15)
        om = np.prod(smooth_step(ratio), axis=1)
        memo.cache[key] = om
        return om

    def _omega_at_vertex(self, u: int, v: int) -> float:
        """Omega(u, v) at the cage vertex v."""
        key = (u, v)
        if key not in self._omega_v:
            self._omega_v[key] = float(self._omega(u, _Memo(self, self.vertices[v][None]))[0])
        return self._omega_v[key]

    def _weight(self, v: int, memo: _Memo) -> np.ndarray:
        """W(v, p) = Omega(v, p) I(v, p) (Eqs. 14, 17), not yet normalized."""
        cs, _, _ = self.join_cage(v)
        W = self._omega(v, memo)
        inside_sets = set(cs)
        for u in self.boundary_vertices_of(cs):
            if u == v:
                continue
            ucs, _, u_interior = self.join_cage(u)
            if not u_interior or not set(ucs) <= inside_sets:
                continue
            om_v = self._omega_at_vertex(u, v)
            if om_v >= 1.0:
                continue
            W = W * smooth_step((1.0 - self._omega(u, memo)) / (1.0 - om_v))
        return W

    def boundary_vertices_of(self, cages: list[int]) -> list[int]:
        return sorted(set().union(*[set(self.boundary[c]) for c in cages]))


def _oriented(face) -> tuple:
    """A face's vertex ids rotated to start at the smallest, keeping its orientation."""
    f = [int(x) for x in face]
    k = f.index(min(f))
    return tuple(f[k:] + f[:k])


def _faces_key(faces: np.ndarray) -> bytes:
    return np.ascontiguousarray(np.sort(np.asarray(faces, np.int64), axis=0)).tobytes()


class _Memo:
    """Coordinates of one set of points w.r.t. the cages a bind needs, each computed once."""

    def __init__(self, rig: Rig, points: np.ndarray) -> None:
        self.rig, self.points, self.cache = rig, points, {}

    def coords(self, key, faces: np.ndarray, kind: str) -> Coordinates:
        key = (key, kind)
        if key not in self.cache:
            self.cache[key] = self.rig._coords(faces, kind, self.points)
        return self.cache[key]


class _Block:
    """One leaf cage's rows of S, dense over the rig vertices and faces its points can reach."""

    def __init__(self, rig: Rig, ci: int, column: dict) -> None:
        cages = {ci} | set(rig.adjacent[ci])
        for v in rig.boundary[ci]:
            cages |= set(rig.join_cage(v)[0])
        self.vcols = np.unique(np.concatenate([rig.cages[c].vertices for c in cages]))
        self.fcols = np.unique([column[_oriented(f)] for c in cages for f in rig.cages[c].faces])
        self.column = column
        self.nv = len(rig.vertices)  # B's columns follow A's in the joint matrix
        self.V: np.ndarray | None = None
        self.F: np.ndarray | None = None

    def _alloc(self, n: int) -> None:
        if self.V is None:
            self.V = np.zeros((n, len(self.vcols)))
            self.F = np.zeros((n, len(self.fcols)))

    def add(self, n, rows, scale, C: Coordinates, broadcast: bool = False) -> None:
        """Adds scale * C to the given rows (all rows when None); broadcast: C is one constant row."""
        self._alloc(n)
        sel = slice(None) if rows is None else rows
        vi = np.searchsorted(self.vcols, C.ids)
        vals = scale[:, None] * (C.vertex[0][None, :] if broadcast else C.vertex)
        if rows is None:
            self.V[:, vi] += vals
        else:
            self.V[np.ix_(sel, vi)] += vals
        if C.face is not None:
            fi = np.searchsorted(self.fcols, [self.column[_oriented(f)] for f in C.faces])
            fv = scale[:, None] * (C.face[0][None, :] if broadcast else C.face)
            if rows is None:
                self.F[:, fi] += fv
            else:
                self.F[np.ix_(sel, fi)] += fv

    def add_vertex(self, rows, values, v: int) -> None:
        self.V[rows, np.searchsorted(self.vcols, v)] += values

    def weights(self, rows: np.ndarray, b: np.ndarray) -> list[WeightBlock]:
        """The block's rows as dense weights over their non-zero columns, points with b = 1 (only T)
        apart from those that blend in J."""
        out = []
        for sel in (b >= 1.0, b < 1.0):
            if not sel.any():
                continue
            V, F = self.V[sel], self.F[sel]
            V = np.where(np.abs(V) > 1e-15, V, 0.0)
            F = np.where(np.abs(F) > 1e-15, F, 0.0)
            vk, fk = np.any(V != 0, axis=0), np.any(F != 0, axis=0)
            out.append(
                WeightBlock(
                    rows=rows[sel],
                    vcols=self.vcols[vk],
                    V=np.ascontiguousarray(V[:, vk]),
                    fcols=self.fcols[fk],
                    F=np.ascontiguousarray(F[:, fk]),
                )
            )
        return out


@dataclass
class WeightBlock:
    """Rows of S for some points: dense weights over the rig vertices and GC faces they use."""

    rows: np.ndarray
    vcols: np.ndarray
    V: np.ndarray
    fcols: np.ndarray
    F: np.ndarray

    @property
    def nbytes(self) -> int:
        return (
            self.rows.nbytes + self.vcols.nbytes + self.V.nbytes + self.fcols.nbytes + self.F.nbytes
        )


@dataclass
class Binding:
    """Everything deformation needs: S(p) = A v' + B (s n') over the recorded GC faces, kept as
    dense blocks of rows over the few columns each leaf cage's points use (A and B as sparse
    matrices on demand, for storage)."""

    rig: Rig
    blocks: list[WeightBlock]
    faces: np.ndarray
    b: np.ndarray  # the boundary weight of each point (the influence map of Fig. 50)
    leaf: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        # One contiguous copy of the blocks for the native kernel; the blocks become views of it.
        self._rows = np.concatenate([k.rows for k in self.blocks]).astype(np.int64)
        self._packed = {}
        for which, cname in (("V", "vcols"), ("F", "fcols")):
            mats = [getattr(k, which) for k in self.blocks]
            cols = [getattr(k, cname).astype(np.int64) for k in self.blocks]
            w = np.concatenate([m.ravel() for m in mats])
            c = np.concatenate(cols)
            table = np.zeros((len(self.blocks), 5), np.int64)
            r0 = c0 = w0 = 0
            for i, (m, cc) in enumerate(zip(mats, cols, strict=True)):
                table[i] = (r0, m.shape[0], c0, len(cc), w0)
                setattr(self.blocks[i], which, w[w0 : w0 + m.size].reshape(m.shape))
                setattr(self.blocks[i], cname, c[c0 : c0 + len(cc)])
                r0, c0, w0 = r0 + m.shape[0], c0 + len(cc), w0 + m.size
            self._packed[which] = (w, c, table)
        r0 = 0
        for k in self.blocks:
            k.rows = self._rows[r0 : r0 + len(k.rows)]
            r0 += len(k.rows)

    @property
    def face_terms(self) -> ScaledNormals:
        """s n' of the recorded GC faces (rest terms computed once per binding)."""
        if "_face_terms" not in self.__dict__:
            self._face_terms = ScaledNormals(self.rig.vertices, self.faces)
        return self._face_terms

    @property
    def nbytes(self) -> int:
        """Memory of the weights deformation reads."""
        return self._rows.nbytes + sum(
            w.nbytes + c.nbytes + t.nbytes for w, c, t in self._packed.values()
        )

    def _sparse(self, which: str) -> csr_matrix:
        n = len(self.b)
        width = len(self.rig.vertices) if which == "V" else len(self.faces)
        parts = [
            (k.rows, k.vcols if which == "V" else k.fcols, getattr(k, which)) for k in self.blocks
        ]
        r = np.concatenate(
            [np.repeat(rows, len(cols)) for rows, cols, _ in parts] or [np.zeros(0, int)]
        )
        c = np.concatenate(
            [np.tile(cols, len(rows)) for rows, cols, _ in parts] or [np.zeros(0, int)]
        )
        w = np.concatenate([m.ravel() for _, _, m in parts] or [np.zeros(0)])
        keep = w != 0
        return csr_matrix((w[keep], (r[keep], c[keep])), shape=(n, width))

    @property
    def A(self) -> csr_matrix:
        """(points, rig vertices) weights of the posed vertices."""
        return self._sparse("V")

    @property
    def B(self) -> csr_matrix:
        """(points, faces) weights of the posed faces' scaled normals (GC)."""
        return self._sparse("F")

    def deform(self, posed: dict[str, np.ndarray]) -> np.ndarray:
        """Points under posed cages ({cage name: its points in the cage file's vertex order}); unlisted cages stay at rest."""
        rig = self.rig
        v = rig.vertices.copy()
        ids_all, pts_all, who = [], [], []
        for name, pts in posed.items():
            if name not in rig.by_name:
                raise UsageError(
                    f"unknown cage '{name}' (cages: {', '.join(c.name for c in rig.cages)})"
                )
            ids = rig.cages[rig.by_name[name]].points
            pts = np.asarray(pts, float)
            if pts.shape != (len(ids), 3):
                raise UsageError(
                    f"cage {name}: {len(pts)} posed points for {len(ids)} cage vertices"
                )
            ids_all.append(ids)
            pts_all.append(pts)
            who += [name] * len(ids)
        if ids_all:
            ids, pts = np.concatenate(ids_all), np.concatenate(pts_all)
            _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
            clash = np.any(np.abs(pts - pts[first][inverse]) > 1e-9, axis=1)
            if clash.any():
                k = int(np.argmax(clash))
                raise UsageError(
                    f"cage {who[k]} and cage {who[first[inverse[k]]]} disagree on a shared vertex"
                )
            v[ids] = pts
        out = np.empty((len(self.b), 3))
        w, c, t = self._packed["V"]
        _native.apply_blocks(w, c, self._rows, t, np.ascontiguousarray(v), out, False)
        if len(self._packed["F"][0]):  # GC face terms
            n = self.face_terms(v)
            w, c, t = self._packed["F"]
            _native.apply_blocks(w, c, self._rows, t, np.ascontiguousarray(n), out, True)
        return out


class Deformed:
    """A posed binding kept current as cage vertices move one at a time (an artist dragging a
    vertex): only the points whose weights use that vertex (and, for GC, its faces) are updated, so
    the cost follows the vertex's reach, which *Cages keeps local (the thesis' deform times, Table 2)."""

    def __init__(self, binding: Binding, posed: dict[str, np.ndarray] | None = None) -> None:
        self.binding = binding
        self.points = binding.deform(posed or {})
        rig = binding.rig
        self.v = rig.vertices.copy()
        for name, pts in (posed or {}).items():
            self.v[rig.cages[rig.by_name[name]].points] = pts
        # (block, column in the block) of every rig vertex and GC face column the blocks use
        self._vpick = _column_picks(binding.blocks, "vcols")
        self._fpick = _column_picks(binding.blocks, "fcols")
        faces = binding.faces
        if len(faces):
            order = np.argsort(faces.ravel(), kind="stable")
            verts = faces.ravel()[order]
            starts = np.searchsorted(verts, np.arange(len(rig.vertices) + 1))
            self._face_of = (order // 3, starts)

    def move(self, cage: str, index: int, position) -> np.ndarray:
        """Moves point ``index`` of ``cage`` (the cage file's order) to ``position``; returns the points."""
        rig, b = self.binding.rig, self.binding
        if cage not in rig.by_name:
            raise UsageError(f"unknown cage '{cage}'")
        ids = rig.cages[rig.by_name[cage]].points
        if not 0 <= index < len(ids):
            raise UsageError(f"cage {cage} has {len(ids)} points, not {index + 1}")
        vid = int(ids[index])
        gc = len(b.faces) and len(b._packed["F"][0])
        if gc:
            order, starts = self._face_of
            touched = order[starts[vid] : starts[vid + 1]]
            before = b.face_terms(self.v, touched)
        delta = np.asarray(position, float) - self.v[vid]
        self.v[vid] += delta
        w, _, table = b._packed["V"]
        picks = self._vpick.get(vid)
        if picks is not None:
            vec = np.ascontiguousarray(np.broadcast_to(delta, (len(picks), 3)))
            _native.add_columns(w, b._rows, table, picks, vec, self.points)
        if gc:
            change = b.face_terms(self.v, touched) - before
            found = [
                (self._fpick[int(f)], i) for i, f in enumerate(touched) if int(f) in self._fpick
            ]
            if found:
                picks = np.concatenate([p for p, _ in found])
                vec = change[np.concatenate([np.full(len(p), i) for p, i in found])]
                w, _, table = b._packed["F"]
                _native.add_columns(
                    w, b._rows, table, picks, np.ascontiguousarray(vec), self.points
                )
        return self.points


def _column_picks(blocks: list[WeightBlock], name: str) -> dict[int, np.ndarray]:
    """{column id: (m, 2) int64 rows of (block, position in the block's columns)} over the blocks."""
    b = np.concatenate([np.full(len(getattr(k, name)), i) for i, k in enumerate(blocks)] or [[]])
    j = np.concatenate([np.arange(len(getattr(k, name))) for k in blocks] or [[]])
    c = np.concatenate([getattr(k, name) for k in blocks] or [[]]).astype(np.int64)
    order = np.argsort(c, kind="stable")
    c, pick = c[order], np.stack([b, j], 1).astype(np.int64)[order]
    cut = np.flatnonzero(np.diff(c)) + 1
    return {
        int(g[0]): p for g, p in zip(np.split(c, cut), np.split(pick, cut), strict=True) if len(g)
    }


def _carry(coords: Coordinates, v: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Points placed by coordinates under cage positions v (GC stretch relative to positions ref)."""
    out = coords.vertex @ v[coords.ids]
    if coords.face is not None:
        out = out + coords.face @ ScaledNormals(ref, coords.faces)(v)
    return out


@dataclass
class _Anchor:
    """How a parent places cage vertices the user moved (4.2.4).

    MVC/GC: the moved points' coordinates w.r.t. the parent where it stood (``ref``), so the parent's
    later changes carry them: v'' = T'_c(v'). HC (defined inside only): the lambda-displacement
    scheme, v'' = T'_c(v) + lambda (T'_c(dv) - T'_c(v)) + E, with dv a point near v inside the cage
    and E the (second-order) residual that makes v'' = v' right after the move."""

    ids: np.ndarray
    coords: Coordinates  # of v' (MVC/GC) or of dv's rest preimage (HC)
    ref: np.ndarray | None = None  # positions the MVC/GC coordinates were computed at
    base: Coordinates | None = None  # HC: rest coordinates of v
    lam: np.ndarray | None = None
    residual: np.ndarray | None = None

    def place(self, v: np.ndarray, rest: np.ndarray) -> np.ndarray:
        if self.base is None:
            return _carry(self.coords, v, self.ref)
        tv = _carry(self.base, v, rest)
        return tv + self.lam[:, None] * (_carry(self.coords, v, rest) - tv) + self.residual


class Pose:
    """Cage positions of a multi-level rig (4.2.4).

    ``move(cage, points)`` sets a cage's points where the user put them, in the current configuration.
    Points no internal cage owns keep that displacement. Points a parent owns are re-anchored to the
    parent as it stands (new coordinates of the moved points for MVC and GC; the lambda-displacement
    scheme for HC, which is defined inside the cage only), so later moves of the parent carry the
    edit along, transformed. Changes propagate downward only; mesh coordinates are never recomputed.
    """

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.offset = np.zeros_like(rig.vertices)  # displacement of vertices no cage owns
        self.parent_of = np.full(len(rig.vertices), "", dtype=object)
        for name, (ids, _) in rig.owned.items():
            self.parent_of[ids] = name
        self.anchors: dict[str, list[_Anchor]] = {name: [] for name in rig.owned}
        self.latest = np.full(len(rig.vertices), -1)  # which anchor of its parent places a vertex

    def positions(self) -> np.ndarray:
        """Current positions of every rig vertex (parents first, then the points they own)."""
        rig = self.rig
        v = rig.vertices + self.offset
        for cage in sorted(rig.internal_cages, key=lambda c: -c.level):
            ids, coords = rig.owned[cage.name]
            placed = _carry(coords, v, rig.vertices)
            keep = self.latest[ids] < 0
            v[ids[keep]] = placed[keep]
            for k, anchor in enumerate(self.anchors[cage.name]):
                mine = self.latest[anchor.ids] == k
                if mine.any():
                    v[anchor.ids[mine]] = anchor.place(v, rig.vertices)[mine]
        return v

    def move(self, name: str, points: np.ndarray) -> None:
        rig = self.rig
        by = {c.name: c for c in rig.all_cages}
        if name not in by:
            raise UsageError(f"unknown cage '{name}'")
        ids = by[name].points
        points = np.asarray(points, float)
        if points.shape != (len(ids), 3):
            raise UsageError(f"cage {name}: {len(points)} points for {len(ids)} cage points")
        current = self.positions()
        size = float(np.ptp(rig.vertices, axis=0).max()) or 1.0
        changed = np.abs(points - current[ids]).max(axis=1) > 1e-12 * size
        free = changed & (self.parent_of[ids] == "")
        self.offset[ids[free]] += points[free] - current[ids[free]]
        for parent in sorted(set(self.parent_of[ids[changed & ~free]])):
            sel = changed & (self.parent_of[ids] == parent)
            anchor = self._anchor(by[parent], ids[sel], points[sel], current)
            self.anchors[parent].append(anchor)
            self.latest[ids[sel]] = len(self.anchors[parent]) - 1

    def _anchor(self, parent: Cage, ids: np.ndarray, target: np.ndarray, v: np.ndarray) -> _Anchor:
        import trimesh  # deferred, as in Rig._check

        rig = self.rig
        if parent.coords != "hc":
            coords = rig._coords(parent.faces, parent.coords, target, cage_at=v)
            return _Anchor(ids=ids, coords=coords, ref=v.copy())
        # lambda-displacement: dv's rest preimage r + delta, with delta along J^-1 U, small and inside.
        rest = rig.vertices
        owned, all_coords = rig.owned[parent.name]
        rows = np.searchsorted(owned, ids)
        base = Coordinates(
            ids=all_coords.ids, vertex=all_coords.vertex[rows], face=None, faces=parent.faces
        )
        r = rest[ids]
        tv = _carry(base, v, rest)
        U = target - tv
        step = 0.25 * rig._hc[_faces_key(parent.faces)].spacing
        jac = np.zeros((len(ids), 3, 3))
        for ax in range(3):
            e = np.zeros(3)
            e[ax] = 0.5 * step
            plus = _carry(rig._coords(parent.faces, "hc", r + e), v, rest)
            minus = _carry(rig._coords(parent.faces, "hc", r - e), v, rest)
            jac[:, :, ax] = (plus - minus) / step
        delta = np.linalg.solve(jac, U[:, :, None])[:, :, 0]
        length = np.linalg.norm(delta, axis=1, keepdims=True)
        delta *= np.minimum(1.0, step / np.maximum(length, 1e-300))
        cage_mesh = trimesh.Trimesh(rest, parent.faces, process=False)
        for _ in range(30):
            out = ~cage_mesh.contains(r + delta)
            if not out.any():
                break
            delta[out] *= 0.5
        coords = rig._coords(parent.faces, "hc", r + delta)
        dU = _carry(coords, v, rest) - tv
        lam = (U * dU).sum(1) / np.maximum((dU * dU).sum(1), 1e-300)
        return _Anchor(ids=ids, coords=coords, base=base, lam=lam, residual=U - lam[:, None] * dU)

    def leaf_points(self) -> dict[str, np.ndarray]:
        """Leaf cages' current points, as ``Binding.deform`` takes them."""
        v = self.positions()
        return {c.name: v[c.points] for c in self.rig.cages}
