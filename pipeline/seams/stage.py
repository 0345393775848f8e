"""The seams stage on an asset folder: ``build_asset`` writes the continuity map of every textured mesh
as sidecar files in ``ASSET_DIR/textures/`` and a ``seams.usda`` layer applying
``SutureContinuityMapAPI``; ``measure_asset``, ``bake_asset`` and ``simulate_asset`` use them."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd
from suture.pipeline import ingest
from suture.pipeline.core.background import Background
from suture.pipeline.core.errors import InputError, OptionError, OutputExists, UsageError
from suture.pipeline.core.heap import keep_freed_memory, share_main_arena
from suture.pipeline.core.images import read_texture, texture_size, write_image
from suture.pipeline.core.layers import TEXTURES, root_layer_path, write_stage_layer
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Indexed, Mesh, Texture
from suture.pipeline.core.results import INTERNAL, OMIT_NONE, Result
from suture.pipeline.core.staging import check_writable
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.core.usd_write import KTX2_ATTR, write_uv_set
from suture.pipeline.seams.bake import ChartEdits, bake_solved_edits
from suture.pipeline.seams.baked import BAKE_LAYER, unbaked
from suture.pipeline.seams.measure import measure_meshes
from suture.pipeline.seams.mirrorfix import bijective_atlas
from suture.pipeline.seams.overlap import overlapping_charts, shared_texels
from suture.pipeline.seams.pairs import distinct, seam_pairs
from suture.pipeline.seams.sewing import ContinuityMap, textured_mesh
from suture.pipeline.seams.sidecar import VERSION, sidecar_names, source_hashes, write_sidecars
from suture.pipeline.seams.simulate import inward_seam_difference, simulate
from suture.pipeline.seams.table import build_table
from suture.pipeline.seams.travelers import build as build_travelers
from suture.pipeline.seams.travelers import build_shared as build_shared_travelers
from suture.pipeline.seams.union import union_mesh
from suture.pipeline.seams.wrapping import MAX_SIDE, Padding, grown_mesh, padding, placed_mesh

LAYER = "seams.usda"
MIN_LEVEL_SIZE = 8  # texels: mips stop before a side gets smaller
BIJECTIVE = "st_bijective"  # the mirror fix's UV set
PHASES = 3  # of building one map, for progress: sewing table, Traveler's Map, sidecars
Progress = Callable[[int, int, str], None]


def _check_border(owner: str, border: int) -> None:
    if not 1 <= border <= 64:
        raise OptionError(owner, "border", f"must be 1..64 texels, not {border}")


@dataclass(frozen=True)
class BuildOptions:
    uv_set: str = "st"
    texture: str | None = None  # only the meshes using this base-colour texture (file name or path)
    resolution: int | None = None  # build for an N x N texture instead of the texture's own size
    border: int = 2  # Traveler's Map security border, texels
    mips: bool = False  # also every mip level (halvings down to MIN_LEVEL_SIZE)
    mirror_fix: bool = False  # charts sharing texture space get their own texels (3.7)
    force: bool = False  # replace existing sidecars and seams.usda
    read: ingest.ReadOptions = ingest.ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        _check_border("BuildOptions", self.border)
        if self.resolution is not None and not 4 <= self.resolution <= 16384:
            raise OptionError(
                "BuildOptions", "resolution", f"must be 4..16384, not {self.resolution}"
            )


@dataclass(frozen=True)
class MirrorFix:
    """Charts given their own texels in a new texture twice as wide, read through a new UV set."""

    moved_charts: tuple[int, ...]
    uv_set: str
    texture: str  # file name in ASSET_DIR/textures
    uv: Indexed = field(metadata=INTERNAL, compare=False)


@dataclass(frozen=True)
class MapReport:
    mesh: str
    texture: str
    level: int
    size: tuple[int, int]
    seam_edges: int
    triangles: int  # shared sewing triangles
    nonshared_triangles: int
    charts: int
    overlapping_charts: tuple[tuple[int, int, int], ...]
    sidecar_bytes: int
    seconds: float
    files: tuple[str, ...]
    warnings: tuple[str, ...]
    mirror_fix: MirrorFix | None = field(default=None, metadata=OMIT_NONE)
    meshes: tuple[str, ...] | None = field(
        default=None, metadata=OMIT_NONE
    )  # a shared map's meshes
    uv_set: str = field(default="st", metadata=INTERNAL)  # the UV set the map was built on
    table: str = field(default="", metadata=INTERNAL)  # its B.table.json
    texture_path: str = field(default="", metadata=INTERNAL)  # the texture file it is of


@dataclass(frozen=True)
class BuildResult(Result):
    layer: Path
    maps: tuple[MapReport, ...]


@dataclass(frozen=True)
class _Plan:
    """One continuity map to build: a mesh's atlas at one mip level."""

    mesh: Mesh
    texture: Texture
    level: int
    width: int
    height: int
    base: str  # the sidecars' base name
    uv_set: str
    sources: dict  # sidecar.source_hashes of the artist's texture and UV set
    # the base colour's sampler: where charts out of 0..1 lie
    wrap: tuple[str, str] = ("repeat", "repeat")
    # the meshes sharing the texture, when the map is theirs (``mesh`` is then their union)
    members: tuple[str, ...] = ()


def textured_meshes(
    asset: Asset, uv_set: str, texture: str | None = None
) -> list[tuple[Mesh, int]]:
    """(mesh, texture index) of ``Asset.base_color_meshes``; ``texture`` (a file name or path) keeps
    those using that texture."""
    return [
        (m, ref.texture)
        for m, ref in asset.base_color_meshes(uv_set, read_through=True)
        if texture is None or asset.textures[ref.texture].name == Path(texture).name
    ]


def level_sizes(width: int, height: int, mips: bool) -> list[tuple[int, int]]:
    """Level 0, then halvings while both sides stay at least MIN_LEVEL_SIZE (3.5)."""
    sizes = [(width, height)]
    while mips and min(sizes[-1]) // 2 >= MIN_LEVEL_SIZE:
        w, h = sizes[-1]
        sizes.append((w // 2, h // 2))
    return sizes


def _base(texture_name: str, mesh: Mesh, level: int, shared: bool = False) -> str:
    """The sidecars' base name: texture stem and mesh name (a shared map: the texture stem alone)."""
    stem = Path(texture_name).stem
    if shared:
        return stem + (f".mip{level}" if level else "")
    name = "".join(c if c.isalnum() or c in "-_" else "_" for c in (mesh.name or "mesh"))
    return f"{stem}.{name}" + (f".mip{level}" if level else "")


def build_asset(
    asset_dir: Path, options: BuildOptions = BuildOptions(), progress: Progress | None = None
) -> BuildResult:
    """Builds, writes and references the continuity maps. ``progress(i, n, label)`` is called before
    each phase (sewing table, Traveler's Map, sidecars) of each map, and before each part of the
    sewing table (``sewing table: texels`` ...)."""
    root = root_layer_path(asset_dir)
    folder = root.parent / TEXTURES
    asset = ingest.load(root, options.read)
    had = _files_in(folder)
    try:
        plans, fixes = _plan(asset, root, folder, options)
        charts: dict = {}
        maps = []
        for step, plan in enumerate(plans):
            label = f"{plan.mesh.name} level {plan.level} ({plan.width}x{plan.height})"

            def phase(k: int, what: str, step=step, label=label) -> None:
                if progress:
                    progress(PHASES * step + k, PHASES * len(plans), f"{label}: {what}")

            maps.append(
                _build_map(
                    plan, folder, options.border, charts, fixes.get(plan.mesh.path or plan.mesh.name),
                    phase,
                )
            )  # fmt: skip
        layer = write_stage_layer(
            root.parent, LAYER, lambda st: _author(st, root, maps, fixes, options.border),
            options.force,
        )  # fmt: skip
    except BaseException:  # the asset as it was: the sidecars this run made go (replaced ones stay)
        _remove_new(folder, had)
        raise
    return BuildResult(layer=layer, maps=tuple(maps))


def _files_in(folder: Path) -> set[str] | None:
    """The names in ``folder``, None when there is no such folder (``_remove_new`` takes them)."""
    return {p.name for p in folder.iterdir()} if folder.is_dir() else None


def _remove_new(folder: Path, had: set[str] | None) -> None:
    """Removes the files of ``folder`` that were not among ``had`` (None: the folder was new)."""
    if not folder.is_dir():
        return
    for p in folder.iterdir():
        if p.is_file() and (had is None or p.name not in had):
            p.unlink(missing_ok=True)
    if had is None and not any(folder.iterdir()):
        folder.rmdir()


def _plan(
    asset: Asset, root: Path, folder: Path, options: BuildOptions
) -> tuple[list[_Plan], dict[str, MirrorFix]]:
    """Every map to build, and the mirror fixes made for them (their textures are written here);
    refuses sidecars that exist unless ``force``."""
    meshes = textured_meshes(asset, options.uv_set, options.texture)
    if not meshes:
        what = f" using texture {Path(options.texture).name}" if options.texture else ""
        raise InputError(
            f"no mesh with a base-colour texture on UV set '{options.uv_set}'{what}", root
        )
    plans, fixes = [], {}
    wraps = {
        id(m): (r.sampler.wrap_s, r.sampler.wrap_t)
        for m, r in asset.base_color_meshes(options.uv_set, read_through=True)
    }
    groups: dict[tuple, list] = {}  # meshes reading one texture the same way share one map
    for m, ti in meshes:
        tex = asset.textures[ti]
        wrap = wraps[id(m)]
        mesh_uv = options.uv_set
        sources = source_hashes(m, options.uv_set, tex)
        if options.mirror_fix:
            fixed = _mirror_fix(m, options.uv_set, tex, folder, options.force)
            if fixed is not None:
                m, tex, fixes[m.path or m.name] = fixed
                mesh_uv = BIJECTIVE
        if options.resolution and mesh_uv == options.uv_set:
            w, h = options.resolution, options.resolution
        else:
            size = texture_size(tex)
            if size is None:
                raise InputError(f"cannot read the header of texture {tex.name}", root)
            w, h = size
            current().check_pixels(w, h, f"texture {tex.name}", root)
        key = (tex.name, str(tex.path), wrap, w, h) if mesh_uv == options.uv_set else (id(m),)
        groups.setdefault(key, []).append((m, tex, mesh_uv, sources, wrap, w, h))
    for members in groups.values():
        m, tex, mesh_uv, sources, wrap, w, h = members[0]
        names: tuple[str, ...] = ()
        if len(members) > 1:
            names = tuple(x[0].path or x[0].name for x in members)
            m = union_mesh([x[0] for x in members], mesh_uv, f"{Path(tex.name).stem}.shared")
            sources = {**source_hashes(m, mesh_uv, tex),
                       "meshes": {n: x[3]["uv_sha256"] for n, x in zip(names, members, strict=True)}}  # fmt: skip
        for level, (lw, lh) in enumerate(level_sizes(w, h, options.mips)):
            base = _base(tex.name, m, level, shared=bool(names))
            for name in sidecar_names(base).values():
                if (folder / name).exists() and not options.force:
                    raise OutputExists(folder / name)
            plans.append(_Plan(m, tex, level, lw, lh, base, mesh_uv, sources, wrap, names))
    return plans, fixes


def _build_map(
    plan: _Plan, folder: Path, border: int, charts: dict, fix: MirrorFix | None, phase=None
) -> MapReport:
    """Builds and writes one map's sidecars; ``charts`` caches each mesh's chart labels across levels;
    ``phase(k, name)`` hears of each of the PHASES."""
    phase = phase or (lambda k, name: None)
    m, lw, lh, uv_set = plan.mesh, plan.width, plan.height, plan.uv_set
    t0 = time.perf_counter()
    key = (m.path or m.name, uv_set)
    phase(0, "sewing table: charts")
    if key not in charts:  # the same at every mip level
        n, lab = chart_ids(m, m.uv_sets[uv_set])
        charts[key] = (n, lab, *placed_mesh(m, uv_set, lab, n, plan.wrap))
    n_charts, labels, m, wrapped = charts[key]  # charts out of 0..1 placed where the sampler reads
    outside, held = wrapped.outside, wrapped.clamped
    # charts beyond a clamp-to-edge edge: sewn as they lie, on the texture grown to hold them
    pad = padding(held, lw, lh)
    if max(pad.size(lw, lh)) > MAX_SIDE:  # too far out to grow the texture to: left out
        outside, held, pad = {**outside, **held}, {}, Padding()
    gw, gh = pad.size(lw, lh)
    m = grown_mesh(m, uv_set, pad, lw, lh)
    overlaps = overlapping_charts(m.uv_sets[uv_set].corners(), labels, 1.0 / max(gw, gh))
    # mirror twins and duplicates are sewn as their original charts; other overlaps are left out
    shared = shared_texels(m, uv_set, labels, overlaps, 1.0 / max(gw, gh))
    excluded = frozenset(list(shared.left_out) + list(outside))
    sewn = None  # the twins' seams lie on their originals': sewn once
    if shared.twins:
        phase(0, "sewing table: seam pairs")
        sewn = distinct(seam_pairs(m, uv_set), shared.labels, 1e-3 / max(gw, gh))
    table = build_table(m, gw, gh, uv_set, excluded, shared.labels, sewn, lambda what: phase(0, f"sewing table: {what}"))  # fmt: skip
    phase(1, "traveler's map")
    travelers = build_travelers(m, gw, gh, uv_set, border, table.pairs, table.inside)
    meta = {"resolution": [gw, gh], "mesh": plan.members[0] if plan.members else m.path or m.name,
            "uv_set": uv_set, "border": border, "texture": plan.texture.name, "level": plan.level,
            "sources": plan.sources}  # fmt: skip
    if pad:
        meta["padding"] = [pad.left, pad.top, pad.right, pad.bottom]
    if plan.members:
        meta["meshes"] = list(plan.members)
    phase(2, "sidecars")
    names = write_sidecars(folder, plan.base, table, travelers, meta)
    seconds = time.perf_counter() - t0
    covered = _charts_present(table.chart)
    empty = sorted(set(range(n_charts)) - set(covered.tolist()) - set(outside) - set(shared.twins))
    left_out = {k: n for k, n in overlaps.items() if k[0] in shared.left_out}
    warnings = _map_warnings(empty, outside, left_out, int(table.pairs.mirrored.sum()), lw, lh)
    if shared.twins and plan.level == 0:
        listed = ", ".join(f"{c} on {r}" for c, r in sorted(shared.twins.items())[:20])
        more = len(shared.twins) - 20
        warnings.append(
            f"chart{'s' if len(shared.twins) > 1 else ''} {listed}{f' and {more} more' if more > 0 else ''} "
            "share texture space as exact copies (mirror twins or duplicates, 3.7): sewn as the "
            "charts they copy, whose texels and seams serve both"
        )
    if wrapped.moved and plan.level == 0:
        listed = ", ".join(map(str, sorted(wrapped.moved)[:20]))
        more = len(wrapped.moved) - 20
        warnings.append(
            f"chart{'s' if len(wrapped.moved) > 1 else ''} {listed}{f' and {more} more' if more > 0 else ''} "
            f"outside the unit UV square mapped into it as the {'/'.join(plan.wrap)} sampler reads "
            f"{'them' if len(wrapped.moved) > 1 else 'it'}, and sewn there"
        )
    if held and plan.level == 0:
        listed = ", ".join(map(str, sorted(held)[:20]))
        more = len(held) - 20
        warnings.append(
            f"chart{'s' if len(held) > 1 else ''} {listed}{f' and {more} more' if more > 0 else ''} "
            f"outside the unit UV square on a clamp-to-edge axis sewn as {'they lie' if len(held) > 1 else 'it lies'}, "
            "on the edge texels the sampler repeats there (the map's grid grown by "
            f"{pad.left}/{pad.top}/{pad.right}/{pad.bottom} texels left/top/right/bottom)"
        )
    if fix is not None and plan.level == 0:
        warnings.append(
            f"mirror fix: charts {', '.join(map(str, fix.moved_charts))} got their own texels in "
            f"{fix.texture} (UV set {BIJECTIVE}); the artist's texture and UVs are unchanged"
        )
    return MapReport(
        mesh=meta["mesh"], texture=plan.texture.name, texture_path=str(plan.texture.path),
        level=plan.level, size=(lw, lh),
        seam_edges=len(table.pairs), triangles=int(len(table.tri_vertex)),
        nonshared_triangles=int(len(table.nonshared)), charts=int(n_charts),
        overlapping_charts=tuple((a, b, n) for (a, b), n in overlaps.items()),
        sidecar_bytes=int(sum((folder / n).stat().st_size for n in names.values())),
        seconds=round(seconds, 3), files=tuple(sorted(names.values())), warnings=tuple(warnings),
        mirror_fix=fix, meshes=plan.members or None, uv_set=uv_set, table=names["table"],
    )  # fmt: skip


def _charts_present(chart: np.ndarray) -> np.ndarray:
    """The sorted chart ids some texel centre lies in (``chart``: (H, W), -1 outside every chart),
    marked a strip of rows at a time (a masked copy of the map and its sort were 0.13 GB at 4096²)."""
    seen = np.zeros(int(chart.max(initial=-1)) + 2, bool)  # its last slot: where -1 lands
    for y in range(0, len(chart), 256):
        seen[chart[y : y + 256]] = True
    return np.flatnonzero(seen[:-1])


def _map_warnings(
    empty: list[int], outside: dict, overlaps: dict, mirrored: int, w: int, h: int
) -> list[str]:
    out = []
    if empty:
        listed = ", ".join(map(str, empty[:20])) + (
            f" and {len(empty) - 20} more" if len(empty) > 20 else ""
        )
        out.append(
            f"chart{'s' if len(empty) > 1 else ''} {listed} cover{'' if len(empty) > 1 else 's'} no texel "
            f"centre at {w}x{h}: sewn through the twin charts' texels (no texel of their own)"
        )
    for c, (lo, hi) in outside.items():
        out.append(
            f"chart {c} lies outside the unit UV square (u {lo[0]:.3g}..{hi[0]:.3g}, v {lo[1]:.3g}..{hi[1]:.3g}) "
            "and cannot be wrapped into it (it spans more than one period of a repeat or mirror axis, or "
            f"lies farther beyond a clamped edge than the map's grid can grow, {MAX_SIDE} texels): its "
            "seams are left out of the map"
        )
    for (a, b), n in overlaps.items():
        out.append(
            f"charts {a} and {b} share texture space ({n} overlapping triangle pairs, a mirrored or "
            "duplicated atlas, 3.7): their seams are left out of the map"
        )
    if mirrored:
        out.append(
            f"{mirrored} seam edges join a mirrored chart to its twin (3.7): their twin is reflected"
        )
    return out


def _author(
    stage, root: Path, maps: list[MapReport], fixes: dict[str, MirrorFix], border: int
) -> None:
    levels: dict[str, list[MapReport]] = {}
    for r in maps:
        for path in r.meshes or (r.mesh,):  # a shared map: every mesh reading its texture
            levels.setdefault(path, []).append(r)
    for path, mine in levels.items():
        prim = stage.GetPrimAtPath(path)
        if not prim:
            raise InputError(f"mesh {path} is not in the composed asset", root)
        prim.ApplyAPI("SutureContinuityMapAPI")
        mine.sort(key=lambda r: r.level)
        top = mine[0]
        fix = fixes.get(path)
        if fix is not None:
            write_uv_set(prim, BIJECTIVE, fix.uv)
        prim.GetAttribute("suture:continuity:table").Set(_rel(top.table))
        prim.GetAttribute("suture:continuity:texture").Set(_texture_ref(root, top))
        prim.GetAttribute("suture:continuity:uvSet").Set(top.uv_set)
        prim.GetAttribute("suture:continuity:resolution").Set(Gf.Vec2i(*top.size))
        prim.GetAttribute("suture:continuity:border").Set(border)
        prim.GetAttribute("suture:continuity:version").Set(VERSION)
        if len(mine) > 1:
            prim.GetAttribute("suture:continuity:mipTables").Set([_rel(r.table) for r in mine])


def _rel(name: str) -> Sdf.AssetPath:
    return Sdf.AssetPath(f"./{TEXTURES}/{name}")


def _texture_ref(root: Path, report: MapReport) -> Sdf.AssetPath:
    """The map's texture where it is, relative to the root layer (a user's or an exported asset
    keeps its textures beside it or in <stem>_textures/, not in textures/)."""
    where = report.texture_path
    if not where or "[" in where:  # inside a .usdz package: by name
        return _rel(report.texture)
    rel = Path(os.path.relpath(where, Path(root).parent)).as_posix()
    return Sdf.AssetPath(rel if rel.startswith("../") else f"./{rel}")


def _mirror_fix(mesh: Mesh, uv_set: str, tex: Texture, folder: Path, force: bool):
    """(mesh with the bijective UV set, its texture, MirrorFix) when charts overlap, else None."""
    img = read_texture(tex)
    h, w = img.shape[:2]
    _, labels = chart_ids(mesh, mesh.uv_sets[uv_set])
    overlaps = overlapping_charts(mesh.uv_sets[uv_set].corners(), labels, 1.0 / max(w, h))
    if not overlaps:
        return None
    atlas = bijective_atlas(mesh, uv_set, img, overlaps)
    name = f"{Path(tex.name).stem}_bijective.png"
    target = folder / name
    check_writable(target, force)
    write_image(target, atlas.texture)
    fixed = dataclasses.replace(mesh, uv_sets={**mesh.uv_sets, BIJECTIVE: atlas.uv})
    fix = MirrorFix(moved_charts=tuple(atlas.moved), uv_set=BIJECTIVE, texture=name, uv=atlas.uv)
    return fixed, Texture(path=target, name=name), fix


@dataclass(frozen=True)
class MeasureOptions:
    uv_set: str = "st"
    read: ingest.ReadOptions = ingest.ReadOptions()  # how the asset's layers and textures are read


@dataclass(frozen=True)
class MeasureResult(Result):
    uv_set: str
    meshes: tuple[
        dict, ...
    ]  # per mesh: plain_bilinear, dilation_2px, baked, continuity_map reports


def measure_asset(
    path: Path, options: MeasureOptions = MeasureOptions(), progress: Progress | None = None
) -> MeasureResult:
    """The cross-seam difference of every textured mesh with seams, filtered four ways (through the
    continuity maps ``seams build`` stored, else built); ``progress(i, n, label)`` is called before
    each mesh."""
    # its filters make and drop texture-sized and seam-sized arrays one after another, on two
    # threads: freed blocks are kept for reuse, from one heap (at 4096², 4,740 charts: 380K page
    # faults -> 240K, 2.0-2.8 s of system CPU -> 1.8)
    keep_freed_memory()
    share_main_arena()
    asset = ingest.load(path, options.read)
    stage = None
    if Path(path).is_dir() or Path(path).suffix.lower() in (".usda", ".usdc", ".usd"):
        stage = Usd.Stage.Open(str(root_layer_path(path)))
    meshes = measure_meshes(asset, options.uv_set, progress, stage, options.read.allow_external)
    if not meshes:
        raise InputError(
            f"no mesh with seams and a base-colour texture on UV set '{options.uv_set}'", path
        )
    return MeasureResult(uv_set=options.uv_set, meshes=tuple(meshes))


@dataclass(frozen=True)
class BakeOptions:
    mesh: str | None = None  # prim path of the textured mesh (optional when there is one)
    border: int = 2
    force: bool = False
    allow_chart_edits: bool = False  # also solve the chart texels seams read (least change)
    read: ingest.ReadOptions = ingest.ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        _check_border("BakeOptions", self.border)


@dataclass(frozen=True)
class BakedTexture:
    """One texture baked once for every mesh that reads it."""

    texture: str  # the artist's texture (file name)
    output: Path
    size: tuple[int, int]
    meshes: tuple[str, ...]
    border_texels: int  # security-border texels filled from twin charts
    chart_edits: ChartEdits = ChartEdits(0, 0, 0.0, 0.0)  # what --allow-chart-edits changed


@dataclass(frozen=True)
class BakeResult(Result):
    output: Path  # the -o texture, or the bake.usda layer rebinding the materials to the baked ones
    size: tuple[int, int]  # of the first texture
    border_texels: int  # security-border texels filled from twin charts, in all
    textures: tuple[BakedTexture, ...] = ()


def _image_format(out: Path) -> str:
    return "float" if out.suffix.lower() == ".exr" else "uint8"


def _bake_groups(asset: Asset, path: Path, mesh: str | None) -> list[tuple[int, list[Mesh]]]:
    """(texture index, the meshes whose base colour it is) to bake: the named mesh's texture, or
    every base-colour texture on UV set st."""
    textured = asset.base_color_meshes("st")
    if mesh is not None:
        wanted = {textured_mesh(asset, path, mesh, "st")[1].texture}
    else:
        if not textured:
            raise InputError("no textured mesh with UV set 'st'", path)
        wanted = {r.texture for _, r in textured}
    return [(ti, [m for m, r in textured if r.texture == ti]) for ti in sorted(wanted)]


def bake_asset(
    asset_dir: Path,
    out: Path | None = None,
    options: BakeOptions = BakeOptions(),
    progress: Progress | None = None,
) -> BakeResult:
    """Seam-aware padded copies of base-colour textures, each baked once for every mesh that reads it:
    the one texture (of ``options.mesh``, or the asset's only one) written to ``out``, or, with no
    ``out``, every texture written to ``ASSET_DIR/textures/STEM_baked.png`` and a ``bake.usda`` layer
    rebinding the materials to them; ``progress(i, n, label)`` hears of each phase."""
    asset = ingest.load(asset_dir, options.read)
    if Path(asset_dir).is_dir() or Path(asset_dir).suffix.lower() in (".usda", ".usdc", ".usd"):
        asset = unbaked(asset, root_layer_path(asset_dir))
    groups = _bake_groups(asset, asset_dir, options.mesh)
    if out is not None and len(groups) > 1:
        names = ", ".join(asset.textures[ti].name for ti, _ in groups)
        raise UsageError(
            f"the meshes read {len(groups)} base-colour textures ({names}): name a mesh, or leave "
            "out the output to bake them all into the asset",
            asset_dir,
        )
    root = None if out is not None else root_layer_path(asset_dir)
    if out is not None:
        targets = [out]
    else:
        stems = [Path(asset.textures[ti].name).stem for ti, _ in groups]
        targets = [root.parent / TEXTURES / f"{stem}_baked.png" for stem in stems]
        check_writable(root.parent / BAKE_LAYER, options.force)
    for t in targets:
        check_writable(t, options.force)
    # what is in textures/ before: if the layer fails, what this run made goes (a --force run's
    # earlier bake stays: the bake.usda the root still names reads it)
    had = _files_in(root.parent / TEXTURES) if out is None else None
    step = progress or (lambda i, n, label: None)
    n = 3 * len(groups)
    baked = []
    for k, ((ti, meshes), target) in enumerate(zip(groups, targets, strict=True)):
        tex = asset.textures[ti]
        label = "" if len(groups) == 1 else f"{tex.name}: "
        step(3 * k, n, f"{label}traveler's map")
        # decoded on a second core while the border map is built from the header's size
        decode = Background(read_texture, tex, name="suture-decode")
        size = texture_size(tex)
        if size is None:
            img = decode.result()  # raises what makes the file unreadable
            size = (img.shape[1], img.shape[0])
        w, h = size
        ref = asset.materials[meshes[0].material].base_color
        wrap = (ref.sampler.wrap_s, ref.sampler.wrap_t)
        placed = [_placed(m, "st", wrap) for m in meshes]  # charts out of 0..1 where they are read
        tm = build_shared_travelers(placed, w, h, "st", options.border)  # all the bake needs
        border, pairs = int((tm.seam >= 0).sum()), tm.pairs
        img = decode.result()
        if img.shape[:2] != (h, w):
            raise InputError(
                f"the texture's header says {w}x{h} but it decodes to "
                f"{img.shape[1]}x{img.shape[0]}", tex.path,
            )  # fmt: skip
        step(3 * k + 1, n, f"{label}least-squares solve")
        held, tm = [tm], None  # handed over: the solve frees the border map once it is filled
        img, edits = bake_solved_edits(
            img, pairs, held.pop(), wrap, in_place=True, edit_charts=options.allow_chart_edits,
        )  # fmt: skip
        decode = None  # the decoded texture is img now
        step(3 * k + 2, n, f"{label}writing")
        write_image(target, img, _image_format(target))
        del img
        baked.append(BakedTexture(
            texture=tex.name, output=target, size=(w, h), meshes=tuple(m.path or m.name for m in meshes),
            border_texels=border, chart_edits=edits,
        ))  # fmt: skip
    output = out
    if out is None:
        pairs = [
            (Path(asset.textures[ti].path), b.output)
            for (ti, _), b in zip(groups, baked, strict=True)
        ]
        try:
            output = write_stage_layer(
                root.parent, BAKE_LAYER, lambda st: _rebind(st, pairs), options.force
            )
        except BaseException:  # the asset is as it was: the baked textures go too
            _remove_new(root.parent / TEXTURES, had)
            raise
    return BakeResult(
        output=output, size=baked[0].size, border_texels=sum(b.border_texels for b in baked),
        textures=tuple(baked),
    )  # fmt: skip


def _placed(mesh: Mesh, uv_set: str, wrap: tuple[str, str]) -> Mesh:
    """``wrapping.placed_mesh`` of one mesh."""
    n, labels = chart_ids(mesh, mesh.uv_sets[uv_set])
    return placed_mesh(mesh, uv_set, labels, n, wrap)[0]


def _rebind(stage, pairs: list[tuple[Path, Path]]) -> None:
    """Points every UsdUVTexture reading one of the textures at its baked copy."""
    swap = {src.resolve(): dst for src, dst in pairs}
    for prim in stage.Traverse():
        if prim.GetTypeName() != "Shader" or prim.GetAttribute("info:id").Get() != "UsdUVTexture":
            continue
        attr = prim.GetAttribute("inputs:file")
        value = attr.Get() if attr else None
        if value is None or not value.resolvedPath:
            continue
        src = Path(value.resolvedPath).resolve()
        if src in swap:
            attr.Set(Sdf.AssetPath(f"./{TEXTURES}/{swap[src].name}"))
            attr.SetCustomDataByKey("suture:bakedFrom", f"./{TEXTURES}/{src.name}")
            original = prim.GetAttribute(KTX2_ATTR)
            if original and original.HasAuthoredValue():  # the baked PNG is the texture now
                original.Block()


@dataclass(frozen=True)
class SimulateOptions:
    mesh: str | None = None
    steps: int = 3000
    through: str = (
        "map"  # map: across seams through the Traveler's Map; plain: no flux across chart edges
    )
    seed: int = 0
    border: int = 2
    force: bool = False
    read: ingest.ReadOptions = ingest.ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        _check_border("SimulateOptions", self.border)
        if not 1 <= self.steps <= 1_000_000:
            raise OptionError("SimulateOptions", "steps", f"must be 1..1000000, not {self.steps}")
        if self.through not in ("map", "plain"):
            raise OptionError(
                "SimulateOptions", "through", f"must be map or plain, not '{self.through}'"
            )


@dataclass(frozen=True)
class SimulateResult(Result):
    output: Path
    steps: int
    through: str
    seconds: float
    size: tuple[int, int]
    inward_seam_rms: float  # how much V differs half a texel either side of the seams


def simulate_asset(
    asset_dir: Path,
    out: Path,
    options: SimulateOptions = SimulateOptions(),
    progress: Progress | None = None,
) -> SimulateResult:
    """Gray-Scott reaction-diffusion in texture space (thesis 3.6), V written to ``out`` scaled to its
    maximum."""
    check_writable(out, options.force)
    cmap = ContinuityMap.load(asset_dir, options.mesh, read=options.read)
    t = time.perf_counter()
    v = simulate(
        cmap.travelers(options.border),
        options.steps,
        options.through,
        options.seed,
        progress=progress,
    )
    seconds = time.perf_counter() - t
    peak = float(v.max())
    write_image(
        out, np.repeat((v / peak if peak > 0 else v)[..., None], 3, axis=2), _image_format(out)
    )
    return SimulateResult(
        output=out, steps=options.steps, through=options.through, seconds=round(seconds, 3),
        size=(cmap.width, cmap.height), inward_seam_rms=round(inward_seam_difference(v, cmap.mesh, cmap.pairs), 5),
    )  # fmt: skip
