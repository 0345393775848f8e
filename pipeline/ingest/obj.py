"""Wavefront OBJ + MTL reader: positions welded, v/vt/vn kept per corner, vertex colours kept.

The file is read in blocks of lines, each parsed with numpy (one pass of C-speed work per block,
Python only for the rare state lines: o, g, usemtl, mtllib), so memory stays proportional to the
mesh, not the text. Faces that give no texture coordinates go to a sibling mesh without a UV set.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from suture.pipeline.core.channels import drop_unused, name_packed
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import open_input, resolve_ref
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh
from suture.pipeline.core.polygons import triangulate
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.weld import weld
from suture.pipeline.ingest.mtl import NAME_COMMENT, read_mtl

BLOCK = 8 << 20  # bytes of text parsed at a time
# comments: lines that start with '#', and what follows '#' on a line of numbers (v, vt, vn, f,
# l, p, s); names keep theirs (3ds Max's "usemtl Material #25", Blender's "Paint_#1")
_COMMENT = re.compile(rb"(?m)^#[^\n]*")
_TRAILING = re.compile(rb"(?m)^((?:v|vt|vn|vp|f|l|p|s) [^#\n]*)#[^\n]*")
_INDENT = re.compile(rb"(^|\n) +")
_WS = bytes.maketrans(b"\t\r\f\v", b"    ")
# corners apart by spaces: with none required, a long run of digits could be split into corners in
# exponentially many ways before the match failed (a fuzzed 1.4e30... corner hung the reader)
_CORNER = rb"[-+]?\d+(?:/[-+]?\d+){0,2}"
_FACE = re.compile(rb" *" + _CORNER + rb"(?: +" + _CORNER + rb")* *")
# line kinds
OTHER, EMPTY, V, VT, VN, F = range(6)


def _kinds(a: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The kind of each line from its first bytes (lines are indentation-free)."""
    n = ends - starts
    pad = np.concatenate([a, np.zeros(3, np.uint8)])
    c0, c1, c2 = pad[starts], pad[starts + 1], pad[starts + 2]
    sp1 = (n == 1) | (c1 == 32)
    sp2 = (n == 2) | (c2 == 32)
    kind = np.full(len(starts), OTHER, np.int8)
    kind[n == 0] = EMPTY
    kind[(n > 0) & (c0 == ord("v")) & sp1] = V
    kind[(n > 1) & (c0 == ord("v")) & (c1 == ord("t")) & sp2] = VT
    kind[(n > 1) & (c0 == ord("v")) & (c1 == ord("n")) & sp2] = VN
    kind[(n > 0) & (c0 == ord("f")) & sp1] = F
    return kind


def _bodies(a: np.ndarray, starts: np.ndarray, ends: np.ndarray, key: int) -> np.ndarray:
    """The bytes of the given lines after their ``key``-byte keyword, each ending in a newline."""
    mark = np.zeros(len(a) + 2, np.int8)
    mark[np.minimum(starts + key, ends)] += 1
    mark[ends + 1] -= 1
    keep = np.cumsum(mark[: len(a)], dtype=np.int8).astype(bool)
    out = a[keep]
    if len(out) and out[-1] != 10:  # the block's last line had no newline
        out = np.concatenate([out, np.array([10], np.uint8)])
    return out


def _tokens(body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(line of each whitespace-separated token, start of each token) in newline-ended bodies."""
    ws = (body == 32) | (body == 10)
    start = ~ws
    start[1:] &= ws[:-1]
    pos = np.flatnonzero(start)
    return np.searchsorted(np.flatnonzero(body == 10), pos), pos


@dataclass
class _State:
    """What the reader carries from one block to the next."""

    path: Path
    options: ReadOptions
    asset: Asset
    line: int = 0  # lines before the block
    counts: list[int] = field(default_factory=lambda: [0, 0, 0])  # v, vt, vn so far
    group: int = 0
    material: int = -1
    groups: list[str] = field(default_factory=list)
    group_ids: dict[str, int] = field(default_factory=dict)
    materials: dict[str, int] = field(default_factory=dict)
    triangles: int = 0
    v: list = field(default_factory=list)
    colors: list = field(default_factory=list)  # (first v row, rgba rows) of coloured v lines
    vt: list = field(default_factory=list)
    vn: list = field(default_factory=list)
    corners: list = field(default_factory=list)  # (K, 3) v, vt, vn: 0-based, -1 = none
    faces: list = field(default_factory=list)  # (F, 4) corner count, group, material, first line
    warned: set = field(default_factory=set)
    textures: dict = field(default_factory=dict)  # texture index by resolved (or written) path
    keep_unknown: bool = False  # a library was missing: usemtl names become plain materials

    def fail(self, msg: str, line: int | None = None) -> None:
        raise InputError(f"line {line}: {msg}" if line is not None else msg, self.path)

    def warn_once(self, key: str, text: str) -> None:
        if key not in self.warned:
            self.warned.add(key)
            self.asset.warnings.append(text)


def _numbers(body: np.ndarray, nlines: int, first_lines: np.ndarray, what: str, st: _State):
    """(values, per-line counts, per-line offsets) of the float lines in ``body``."""
    tline, _ = _tokens(body)
    counts = np.bincount(tline, minlength=nlines)
    try:
        vals = np.fromstring(body.tobytes(), dtype=np.float64, sep=" ")
    except ValueError:
        vals = None
    if vals is None or len(vals) != len(tline):
        for k, text in enumerate(body.tobytes().split(b"\n")[:nlines]):
            try:
                [float(x) for x in text.split()]
            except ValueError:
                st.fail(f"malformed {what} line (not a number): '{text.decode(errors='replace').strip()}'",
                        int(first_lines[k]))  # fmt: skip
        st.fail(f"malformed {what} line (not a number)")
    return vals, counts, np.cumsum(counts) - counts


def _vertices(body, line_no, kind: int, st: _State) -> None:
    what = ("v", "vt", "vn")[kind - V]
    vals, counts, off = _numbers(body, len(line_no), line_no, what, st)
    need = {V: 3, VT: 1, VN: 3}[kind]
    short = np.flatnonzero(counts < need)
    if len(short):
        st.fail(
            f"{what} line needs {need} numbers, has {int(counts[short[0]])}", int(line_no[short[0]])
        )
    if kind == V:
        st.v.append(vals[off[:, None] + np.arange(3)])
        coloured = np.flatnonzero(counts >= 6)
        if len(coloured):
            rgba = np.ones((len(coloured), 4), np.float32)
            nc = np.minimum(counts[coloured] - 3, 4)
            for c in range(4):
                has = nc > c
                rgba[has, c] = vals[off[coloured[has]] + 3 + c]
            st.colors.append((st.counts[0] + coloured, rgba, nc))
    elif kind == VT:
        uv = np.zeros((len(counts), 2))
        uv[:, 0] = vals[off]
        two = counts >= 2
        uv[two, 1] = vals[off[two] + 1]
        st.vt.append(uv)
    else:
        st.vn.append(vals[off[:, None] + np.arange(3)].astype(np.float32))


def _corner_fields(raw: bytes, tpos: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
    """(the numbers of the corners, fields per corner) of face bodies whose '//' became '/0/'."""
    b = np.frombuffer(raw, np.uint8)
    slash = np.flatnonzero(b == ord("/"))
    nfield = np.ones(len(tpos), np.int64)
    if len(slash):
        nfield += np.bincount(np.searchsorted(tpos, slash, side="right") - 1, minlength=len(tpos))
    try:
        nums = np.fromstring(
            raw.replace(b"/", b" ") if len(slash) else raw, dtype=np.int64, sep=" "
        )
    except ValueError:
        return None, nfield
    return nums, nfield


def _faces(body, line_no, before: np.ndarray, state: np.ndarray, st: _State) -> None:
    """Face lines: ``before`` is (lines, 3) v/vt/vn counts before each, ``state`` (lines, 2) its
    group and material."""
    raw = body.tobytes().replace(b"//", b"/0/")
    tline, tpos = _tokens(np.frombuffer(raw, np.uint8))
    ncorner = np.bincount(tline, minlength=len(line_no))
    few = np.flatnonzero(ncorner < 3)
    if len(few):
        st.fail("face with fewer than 3 corners", int(line_no[few[0]]))
    nums, nfield = _corner_fields(raw, tpos)
    if nums is None or len(nums) != int(nfield.sum()) or nfield.max() > 3:
        lines = raw.split(b"\n")[: len(line_no)]
        k = next((i for i, t in enumerate(lines) if not _FACE.fullmatch(t)), 0)
        text = body.tobytes().split(b"\n")[k].decode(errors="replace").strip()
        st.fail(f"malformed face corner in 'f {text}'", int(line_no[k]))
    if (nfield == nfield[0]).all():
        fields = np.zeros((len(tpos), 3), np.int64)
        fields[:, : nfield[0]] = nums.reshape(len(tpos), nfield[0])
    else:
        fields = np.zeros((len(tpos), 3), np.int64)
        at = np.cumsum(nfield) - nfield
        for c in range(3):
            has = nfield > c
            fields[has, c] = nums[at[has] + c]
    if (fields[:, 0] == 0).any():
        bad = int(np.argmax(fields[:, 0] == 0))
        st.fail("face v index 0 (OBJ indices start at 1)", int(line_no[tline[bad]]))
    for c, what in enumerate(("v", "vt", "vn")):
        col = fields[:, c]
        neg = col < 0
        if neg.any():
            rel = before[tline, c]
            bad = np.flatnonzero(neg & (-col > rel))
            if len(bad):
                k = bad[0]
                st.fail(f"face {what} index {int(col[k])} out of range ({int(rel[k])} {what} so far)",
                        int(line_no[tline[k]]))  # fmt: skip
            col[neg] += rel[neg] + 1
        huge = np.flatnonzero(col >= 1 << 31)
        if len(huge):
            k = huge[0]
            st.fail(f"face {what} index {int(col[k])} out of range", int(line_no[tline[k]]))
    fields -= 1  # 0-based; absent (0) becomes -1
    st.triangles += int(ncorner.sum()) - 2 * len(ncorner)
    current().check_triangles(st.triangles, st.path)
    st.corners.append(fields.astype(np.int32))
    st.faces.append(np.stack([ncorner, state[:, 0], state[:, 1], line_no], axis=1).astype(np.int32))


def _state_line(text: str, number: int, st: _State) -> None:
    """o, g, usemtl, mtllib and the lines suture skips."""
    key, _, arg = text.partition(" ")
    arg = NAME_COMMENT.sub("", arg.strip())
    if key in ("o", "g"):
        name = arg or st.path.stem
        if name not in st.group_ids:
            st.group_ids[name] = len(st.groups)
            st.groups.append(name)
        st.group = st.group_ids[name]
    elif key == "usemtl":
        if arg not in st.materials:
            if st.keep_unknown:
                st.asset.materials.append(Material(name=arg, metallic_factor=0.0))
                st.materials[arg] = len(st.asset.materials) - 1
            else:
                st.warn_once(
                    f"usemtl {arg}", f"material '{arg}' is not defined; faces use no material"
                )
        st.material = st.materials.get(arg, -1)
    elif key == "mtllib":
        _mtllib(arg, st)
    elif key in ("l", "p"):
        st.warn_once("lp", "point/line elements skipped")
    elif key in ("vp", "cstype", "deg", "curv", "curv2", "surf", "parm", "trim", "hole"):
        st.warn_once("free", "free-form curves and surfaces skipped")


def _mtllib(arg: str, st: _State) -> None:
    """Reads the named libraries by the path rules (a name with spaces is tried whole first)."""
    names = [arg] if arg and _exists_beside(arg, st.path) else arg.split()
    names = names[: next((i for i, n in enumerate(names) if n.startswith("#")), len(names))]
    for name in names:
        try:
            lib = resolve_ref(name, st.path, "material library", st.options.allow_external,
                              st.asset.warnings)  # fmt: skip
        except MissingFile:
            if not st.options.allow_missing:
                raise
            st.asset.warnings.append(
                f"material library '{name}' not found; the materials it names are kept by name"
            )
            st.asset.missing_libraries.append(name)
            st.keep_unknown = True
            continue
        st.materials.update(read_mtl(lib, st.path, st.asset, st.options, st.textures))


def _exists_beside(name: str, path: Path) -> bool:
    try:
        return " " in name and (path.parent / name.replace("\\", "/")).is_file()
    except (OSError, ValueError):  # a name too long for the file system, or with a NUL
        return False


def _block(text: bytes, st: _State) -> None:
    if b"\0" in text:
        st.fail("not a text file (binary data)")
    text = text.translate(_WS)
    if text[:1] == b" " or b"\n " in text:
        text = _INDENT.sub(rb"\1", text)
    if b"#" in text:
        text = _TRAILING.sub(rb"\1", _COMMENT.sub(b"", text))
    a = np.frombuffer(text, np.uint8)
    nl = np.flatnonzero(a == 10)
    starts = np.concatenate([[0], nl + 1])
    ends = np.concatenate([nl, [len(a)]])
    if ends[-1] == starts[-1]:  # nothing after the last newline
        starts, ends = starts[:-1], ends[:-1]
    kind = _kinds(a, starts, ends)
    numbers = st.line + 1 + np.arange(len(starts))
    is_v = np.stack([kind == V, kind == VT, kind == VN], axis=1)
    before = np.cumsum(is_v, axis=0) - is_v + np.asarray(st.counts)
    # State lines in order; each face line then takes the state of the last one before it.
    events = np.flatnonzero(kind == OTHER)
    ev_state = np.empty((len(events) + 1, 2), np.int64)
    ev_state[0] = (st.group, st.material)
    for i, li in enumerate(events):
        _state_line(text[starts[li] : ends[li]].decode("utf-8", "replace").strip(), numbers[li], st)
        ev_state[i + 1] = (st.group, st.material)
    for k in (V, VT, VN):
        sel = np.flatnonzero(kind == k)
        if len(sel):
            _vertices(_bodies(a, starts[sel], ends[sel], 1 if k == V else 2), numbers[sel], k, st)
    sel = np.flatnonzero(kind == F)
    if len(sel):
        state = ev_state[np.searchsorted(events, sel)]
        _faces(_bodies(a, starts[sel], ends[sel], 1), numbers[sel], before[sel], state, st)
    st.counts = [int(x) for x in before[-1] + is_v[-1]] if len(kind) else st.counts
    st.line += len(starts)


def _used(idx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(the rows of n that ``idx`` uses, in order; ``idx`` renumbered over them), without a sort."""
    mask = np.zeros(n, bool)
    mask[idx] = True
    remap = np.cumsum(mask, dtype=np.int32) - 1
    return np.flatnonzero(mask), remap[idx]


def _compact(values: np.ndarray, idx: np.ndarray) -> Indexed:
    used, local = _used(idx, len(values))
    return Indexed(values[used], local)


def read_obj(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads an OBJ file (and its MTL libraries and textures, by the path rules)."""
    path = Path(path)
    asset = Asset(name=path.stem, source=path)
    st = _State(
        path=path, options=options, asset=asset, groups=[path.stem], group_ids={path.stem: 0}
    )
    with open_input(path) as f:
        rest = f.read(3)
        if rest == b"\xef\xbb\xbf":  # a UTF-8 byte-order mark (Windows tools write one)
            rest = b""
        while True:
            chunk = f.read(BLOCK)
            if not chunk:
                break
            chunk = rest + chunk
            cut = chunk.rfind(b"\n") + 1
            if cut == 0:
                if len(chunk) > 4 * BLOCK:
                    st.fail(f"a line longer than {4 * BLOCK >> 20} MiB")
                rest = chunk
                continue
            rest = chunk[cut:]
            _block(chunk[:cut], st)
        if rest:
            _block(rest, st)
    if st.line == 0:
        st.fail("file is empty")
    return _assemble(st)


def _assemble(st: _State) -> Asset:
    asset = st.asset
    P = np.concatenate(st.v) if st.v else np.zeros((0, 3))
    if len(P) == 0 or not st.faces:
        st.fail("no faces" if len(P) else "no vertices")
    if not np.all(np.isfinite(P)):
        first = int(np.nonzero(~np.all(np.isfinite(P), 1))[0][0]) + 1
        st.fail(f"NaN/Inf vertex positions (first at v {first})")
    T = np.concatenate(st.vt) if st.vt else np.zeros((0, 2))
    N = np.concatenate(st.vn) if st.vn else np.zeros((0, 3), np.float32)
    corners = np.concatenate(st.corners)
    faces = np.concatenate(st.faces)
    st.corners, st.faces = [], []
    ncorner = faces[:, 0]
    start = np.cumsum(ncorner) - ncorner
    for c, (count, what) in enumerate(((len(P), "v"), (len(T), "vt"), (len(N), "vn"))):
        bad = np.flatnonzero(corners[:, c] >= count)
        if len(bad):
            face = int(np.searchsorted(start, bad[0], side="right")) - 1
            st.fail(f"face {what} index {int(corners[bad[0], c]) + 1} out of range ({count} {what})",
                    int(faces[face, 3]))  # fmt: skip
    # A face has UVs (normals) when every corner gives them.
    face_uv = np.minimum.reduceat(corners[:, 1], start) >= 0
    face_n = np.minimum.reduceat(corners[:, 2], start) >= 0
    partial = int(((np.maximum.reduceat(corners[:, 1], start) >= 0) & ~face_uv).sum())
    if partial:
        asset.warnings.append(
            f"{partial} faces give texture coordinates on only some corners; read without UVs"
        )
    colours = None
    if st.colors:
        colours = np.ones((len(P), 4), np.float32)
        given = np.zeros((len(P), 4), bool)  # the channels the file gave
        for rows, rgba, nc in st.colors:
            colours[rows] = rgba
            given[rows] = np.arange(4) < nc[:, None]
        values = colours[given]
        if values.max() > 1.0 + 1e-3:
            if values.max() <= 255.0 and np.array_equal(values, np.round(values)):
                colours[given] = values / np.float32(255)  # whole numbers 0..255 (scanners)
                asset.warnings.append("vertex colours above 1 read as 0..255 values")
            else:
                asset.warnings.append("vertex colours outside 0..1 clipped")
        np.clip(colours, 0.0, 1.0, out=colours)
    first, inverse = weld(P)
    points = P[first]
    # One mesh per (group, material), faces without UVs in a sibling; in file order within each.
    key = (
        (faces[:, 1].astype(np.int64) << 32) + ((faces[:, 2].astype(np.int64) + 1) << 1) + ~face_uv
    )
    if (key == key[0]).all():
        parts = [np.arange(len(faces))]
    else:
        order = np.argsort(key, kind="stable")
        parts = np.split(order, np.flatnonzero(np.diff(key[order])) + 1)
    several_materials = len(np.unique(faces[:, 2])) > 1
    with_uv = {(int(faces[p[0], 1]), int(faces[p[0], 2])) for p in parts if face_uv[p[0]]}
    for part in parts:
        f0 = part[0]
        g, m, nouv = int(faces[f0, 1]), int(faces[f0, 2]), not face_uv[f0]
        # the faces' triangles (fans, concave faces triangulated): ids into ``corners``
        tri, _ = triangulate(P, corners[:, 0], ncorner[part], start[part])
        cs = corners[tri.reshape(-1)]
        del tri
        used_pts, local = _used(inverse[cs[:, 0]], len(points))
        name = st.groups[g]
        if m >= 0 and several_materials:
            name = f"{name}_{asset.materials[m].name}"
        if nouv and (g, m) in with_uv:
            name = f"{name}_no_uv"
        mesh = Mesh(name=name, points=points[used_pts], triangles=local.reshape(-1, 3), material=m)
        if not nouv:
            mesh.uv_sets["st"] = _compact(T, cs[:, 1])
        has_n = face_n[part]
        if has_n.all():
            mesh.normals = _compact(N, cs[:, 2])
        elif has_n.any():
            asset.warnings.append(
                f"mesh {name}: some faces have normals and some do not; normals dropped"
            )
        if colours is not None:
            mesh.colors = _compact(colours, cs[:, 0])
        asset.meshes.append(mesh)
    asset.up_axis = "Y"
    drop_unused(asset)
    name_packed(asset.textures)
    return asset
