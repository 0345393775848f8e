"""Wavefront OBJ + MTL writer (world-space positions, textures copied beside)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.channels import Channel, Packed, file_name
from suture.pipeline.core.model import Asset, Texture
from suture.pipeline.core.names import unique, unique_file
from suture.pipeline.core.staging import write_set
from suture.pipeline.core.transforms import y_up_meters

NO_MATERIAL = "suture_no_material"  # what faces without a material read after another's


def _faces(cols: list[np.ndarray], no_uv: bool) -> str:
    """``f`` lines of triangles from per-corner 1-based columns: v, then vt and/or vn."""
    c = np.stack(cols, axis=1).reshape(-1, 3, len(cols))
    if len(cols) == 1:
        return "".join("f %d %d %d\n" % tuple(r) for r in c[:, :, 0].tolist())
    if no_uv:  # v//vn
        corner = ["%d//%d" % (a, b) for a, b in c.reshape(-1, 2).tolist()]
    elif len(cols) == 2:
        corner = ["%d/%d" % (a, b) for a, b in c.reshape(-1, 2).tolist()]
    else:
        corner = ["%d/%d/%d" % (a, b, d) for a, b, d in c.reshape(-1, 3).tolist()]
    return "".join(
        f"f {corner[i]} {corner[i + 1]} {corner[i + 2]}\n" for i in range(0, len(corner), 3)
    )


def _rows(prefix: str, arr: np.ndarray) -> str:
    if len(arr) == 0:
        return ""
    fmt = " ".join(["%.9g"] * arr.shape[1])
    return "".join(f"{prefix} " + fmt % tuple(r) + "\n" for r in arr.tolist())


def write_obj(asset: Asset, out: Path, force: bool = False) -> list[Path]:
    """Writes ``out`` and ``<stem>.mtl``; node transforms are applied to the points."""
    out = Path(out)
    mtl = out.with_suffix(".mtl")
    parts = []
    base_v = base_t = base_n = 0
    frame = y_up_meters(asset.up_axis, asset.meters_per_unit)  # OBJ readers expect +Y up, metres
    placed = [
        (m, w if frame is None else w @ frame)
        for i, m in enumerate(asset.meshes)
        for w in asset.placements(i)
    ]
    if asset.curves:
        asset.warnings.append(f"not carried in OBJ: {len(asset.curves)} point/line primitive(s)")
    current, plain = -1, False  # the material a usemtl set; whether NO_MATERIAL was needed
    mat_names = _material_names(asset)
    for mesh, w in placed:  # OBJ has no instancing: each placement is written out
        pts = np.c_[mesh.points, np.ones(len(mesh.points))] @ w
        parts.append(f"o {mesh.name}\n" + _rows("v", pts[:, :3]))
        uv = mesh.uv_sets.get("st") or next(iter(mesh.uv_sets.values()), None)
        if uv is not None:
            parts.append(_rows("vt", uv.values))
        if mesh.normals is not None:
            n = mesh.normals.values @ np.linalg.inv(w[:3, :3]).T
            parts.append(
                _rows("vn", n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30))
            )
        # a usemtl before each material's faces; faces of none first (OBJ's material carries on)
        for part in sorted(mesh.by_material(), key=lambda p: p.material >= 0):
            part_uv = part.uv_sets.get("st") or next(iter(part.uv_sets.values()), None)
            cols = [part.triangles.reshape(-1) + 1 + base_v]
            if part_uv is not None:
                cols.append(part_uv.indices + 1 + base_t)
            if part.normals is not None:
                cols.append(part.normals.indices + 1 + base_n)
            if part.material >= 0:
                parts.append(f"usemtl {mat_names[part.material]}\n")
                current = part.material
            elif current >= 0:  # faces of no material after another's: a plain one of their own
                parts.append(f"usemtl {NO_MATERIAL}\n")
                current, plain = -1, True
            parts.append(_faces(cols, part_uv is None))
        if uv is not None:
            base_t += len(uv.values)
        if mesh.normals is not None:
            base_n += len(mesh.normals.values)
        base_v += len(mesh.points)
    baked = _baked_metal_rough(asset, mat_names)
    written = [t for t in asset.textures if not t.missing] + list(baked.values())
    textures = list(dict.fromkeys(t.name for t in written))
    sidecars = ([mtl.name] if asset.materials else []) + textures

    def write(folder: Path, name_of) -> None:
        head = f"# suture\nmtllib {name_of(mtl.name)}\n" if asset.materials else "# suture\n"
        (folder / out.name).write_text(head + "".join(parts))
        if asset.materials:
            lines = []
            for m, name in zip(asset.materials, mat_names, strict=True):
                r, g, b, a = m.base_color_factor
                lines.append(f"newmtl {name}\nKd {r:.9g} {g:.9g} {b:.9g}\nd {a:.9g}\n")
                # the PBR extension's roughness and metallic (Blender, Substance read them)
                # with maps written, the maps hold the values (``_baked_metal_rough``)
                mr = m.metallic_roughness is not None
                mr = mr and not asset.textures[m.metallic_roughness.texture].missing
                rough, metal = (1.0, 1.0) if mr else (m.roughness_factor, m.metallic_factor)
                lines.append(f"Pr {rough:.9g}\nPm {metal:.9g}\n")
                if any(m.emissive_factor):
                    strength = (m.extensions or {}).get("KHR_materials_emissive_strength", {})
                    k = strength.get("emissiveStrength", 1.0) if isinstance(strength, dict) else 1.0
                    k = float(k) if isinstance(k, int | float) else 1.0
                    lines.append("Ke %.9g %.9g %.9g\n" % tuple(k * v for v in m.emissive_factor))
                for key, ref in (
                    ("map_Kd", m.base_color),
                    ("map_Bump", m.normal),
                    ("map_Ke", m.emissive),
                ):
                    if ref is not None:
                        t = asset.textures[ref.texture]
                        lines.append(
                            f"{key} {t.path.as_posix() if t.missing else name_of(t.name)}\n"
                        )
                if mr:  # glTF's G and B, as the PBR extension's maps
                    t = baked.get(id(m), asset.textures[m.metallic_roughness.texture])
                    file = name_of(t.name)
                    lines.append(f"map_Pr -imfchan g {file}\nmap_Pm -imfchan b {file}\n")
            if plain:
                lines.append(f"newmtl {NO_MATERIAL}\nKd 0.8 0.8 0.8\nd 1\n")
            (folder / name_of(mtl.name)).write_text("".join(lines))
        for t in written:
            (folder / name_of(t.name)).write_bytes(t.read_bytes())

    write_set(out, sidecars, write, force)
    return [out] + [out.parent / n for n in sidecars]


def _baked_metal_rough(asset: Asset, names: list[str]) -> dict[int, Texture]:
    """Metallic-roughness textures with their factors multiplied in, by material, where a factor
    is not 1: an MTL's map_Pr and map_Pm give the value alone (suture's reader, as Blender writes
    Pr and Pm beside them)."""
    out: dict[int, Texture] = {}
    taken = {t.name for t in asset.textures}
    for m, name in zip(asset.materials, names, strict=True):
        ref = m.metallic_roughness
        if ref is None or (m.roughness_factor, m.metallic_factor) == (1.0, 1.0):
            continue
        t = asset.textures[ref.texture]
        if t.missing:
            continue
        sources = (1.0, Channel(t, 1, m.roughness_factor), Channel(t, 2, m.metallic_factor), 1.0)
        file = unique_file(file_name(name, "metallicRoughness"), taken)
        taken.add(file)
        out[id(m)] = Packed(sources).texture(file)
    return out


def _material_names(asset) -> list[str]:
    """Each material's MTL name: its name on one line, its runs of whitespace one space (a name is
    the rest of its line), unique (a reader takes two of one name as one material)."""
    taken: set[str] = {NO_MATERIAL}
    return [unique(" ".join(m.name.split()) or "material", taken) for m in asset.materials]
