"""Wavefront OBJ + MTL reader (positions welded, v/vt/vn kept per corner)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import read_input
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Texture, TextureRef
from suture.pipeline.core.weld import weld
from suture.pipeline.ingest.options import ReadOptions


def _floats(rows: list[list[str]], width: int, what: str, path: Path) -> np.ndarray:
    if not rows:
        return np.zeros((0, width))
    try:
        return np.array([r[:width] + ["0"] * (width - len(r)) for r in rows], dtype=np.float64)
    except ValueError:
        raise InputError(f"malformed {what} line (not a number)", path) from None


def _read_mtl(path: Path, asset: Asset, warn: list[str]) -> dict[str, int]:
    """Materials of an MTL library, by name; textures must exist."""
    out: dict[str, int] = {}
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        warn.append(f"material library {path.name} not found; materials dropped")
        return out
    cur: Material | None = None
    textures: dict[str, int] = {}

    def tex(arg: str) -> TextureRef:
        # Options like "-bm 1.0 file" precede the file name; paths may use backslashes.
        parts = arg.split()
        name = parts[-1].replace("\\", "/") if parts else ""
        p = (path.parent / name).resolve()
        if not p.is_file():
            raise InputError(f"missing texture file '{name}' (from {path.name})", path)
        if str(p) not in textures:
            textures[str(p)] = len(asset.textures)
            asset.textures.append(Texture(path=p, name=p.name))
        return TextureRef(texture=textures[str(p)])

    for raw in lines:
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, _, arg = line.partition(" ")
        arg = arg.strip()
        k = key.lower()
        if k == "newmtl":
            cur = Material(name=arg or f"material_{len(asset.materials)}", metallic_factor=0.0)
            out[arg] = len(asset.materials)
            asset.materials.append(cur)
        elif cur is None:
            continue
        elif k == "kd":
            v = [float(x) for x in arg.split()[:3]]
            cur.base_color_factor = (*v, cur.base_color_factor[3])
        elif k == "d":
            cur.base_color_factor = (*cur.base_color_factor[:3], float(arg.split()[0]))
            if cur.base_color_factor[3] < 1.0:
                cur.alpha_mode = "BLEND"
        elif k == "ke":
            cur.emissive_factor = tuple(float(x) for x in arg.split()[:3])
        elif k == "ns":
            cur.roughness_factor = float(
                np.clip(1.0 - np.sqrt(max(float(arg.split()[0]), 0.0) / 1000.0), 0.0, 1.0)
            )
        elif k == "map_kd":
            cur.base_color = tex(arg)
        elif k in ("map_bump", "bump", "norm"):
            cur.normal = tex(arg)
        elif k == "map_ke":
            cur.emissive = tex(arg)
    return out


def read_obj(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads an OBJ file (and its MTL libraries and textures)."""
    path = Path(path)
    text = read_input(path).decode("utf-8", errors="replace")
    if not text.strip():
        raise InputError("file is empty", path)
    asset = Asset(name=path.stem, source=path)
    v: list[list[str]] = []
    vt: list[list[str]] = []
    vn: list[list[str]] = []
    faces: list[tuple[int, int, list[str]]] = []  # (group, material, corner tokens)
    groups: list[str] = [path.stem]
    materials: dict[str, int] = {}
    mat = -1
    group = 0
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line[0] == "#":
            continue
        parts = line.split()
        key = parts[0]
        if key == "v":
            v.append(parts[1:4])
        elif key == "vt":
            vt.append(parts[1:3])
        elif key == "vn":
            vn.append(parts[1:4])
        elif key == "f":
            if len(parts) < 4:
                raise InputError(f"face with fewer than 3 corners: '{line}'", path)
            faces.append((group, mat, parts[1:]))
        elif key in ("o", "g"):
            name = " ".join(parts[1:]) or path.stem
            if name not in groups:
                groups.append(name)
            group = groups.index(name)
        elif key == "mtllib":
            for lib in line[6:].strip().replace("\\", "/").split():
                materials.update(_read_mtl(path.parent / lib, asset, asset.warnings))
        elif key == "usemtl":
            name = line[6:].strip()
            if name not in materials:
                asset.warnings.append(f"material '{name}' is not defined; faces use no material")
            mat = materials.get(name, -1)
        elif key in ("l", "p") and "point/line elements skipped" not in asset.warnings:
            asset.warnings.append("point/line elements skipped")
    P = _floats(v, 3, "v", path)
    T = _floats(vt, 2, "vt", path)
    N = _floats(vn, 3, "vn", path)
    if len(P) == 0 or not faces:
        raise InputError("no faces" if len(P) else "no vertices", path)
    if not np.all(np.isfinite(P)):
        raise InputError(
            f"NaN/Inf vertex positions (first at v {int(np.nonzero(~np.all(np.isfinite(P), 1))[0][0]) + 1})",
            path,
        )
    # Fan-triangulate each face and resolve v/vt/vn (1-based, negative = relative).
    corners: list[list[int]] = []
    tri_group: list[tuple[int, int]] = []
    for g, m, toks in faces:
        ids = []
        for tok in toks:
            f = tok.split("/")
            try:
                ids.append(
                    [
                        int(f[0]),
                        int(f[1]) if len(f) > 1 and f[1] else 0,
                        int(f[2]) if len(f) > 2 and f[2] else 0,
                    ]
                )
            except ValueError:
                raise InputError(f"malformed face corner '{tok}'", path) from None
        for k in range(1, len(ids) - 1):
            corners.extend([ids[0], ids[k], ids[k + 1]])
            tri_group.append((g, m))
    C = np.array(corners, dtype=np.int64)
    for col, (count, what) in enumerate(((len(P), "v"), (len(T), "vt"), (len(N), "vn"))):
        c = C[:, col]
        c = np.where(c < 0, c + count + 1, c)
        used = C[:, col] != 0
        if col and not used.any():
            C[:, col] = -1
            continue
        if col and not used.all():
            raise InputError(f"some faces have {what} indices and some do not", path)
        bad = (c < 1) | (c > count)
        if bad.any():
            raise InputError(
                f"face {what} index {int(C[np.nonzero(bad)[0][0], col])} out of range ({count} {what})",
                path,
            )
        C[:, col] = c - 1
    first, inverse = weld(P)
    points = P[first]
    keys = np.array(tri_group, dtype=np.int64)
    for key in np.unique(keys, axis=0):
        sel = np.nonzero(np.all(keys == key, axis=1))[0]
        cs = C.reshape(-1, 3, 3)[sel].reshape(-1, 3)
        used_pts, local = np.unique(inverse[cs[:, 0]], return_inverse=True)
        name = groups[key[0]]
        if key[1] >= 0 and len(np.unique(keys[:, 1])) > 1:
            name = f"{name}_{asset.materials[key[1]].name}"
        mesh = Mesh(
            name=name,
            points=points[used_pts],
            triangles=local.reshape(-1, 3).astype(np.int32),
            material=int(key[1]),
        )
        if cs[0, 1] >= 0:
            mesh.uv_sets["st"] = Indexed(T, cs[:, 1].astype(np.int32))
        if cs[0, 2] >= 0:
            mesh.normals = Indexed(N.astype(np.float32), cs[:, 2].astype(np.int32))
        asset.meshes.append(mesh)
    asset.up_axis = "Y"
    return asset
