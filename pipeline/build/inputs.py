"""The build's inputs: the mesh files its globs match, their asset names, and every file each
references (glTF buffers and images, OBJ material libraries and their maps, USD layers and assets)."""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from suture.pipeline.core.errors import InputError, UsageError
from suture.pipeline.core.files import MESH_FORMATS, USD_FORMATS
from suture.pipeline.core.walk import ROOT, folder_inputs, is_asset_folder

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr", ".tga", ".bmp", ".tif", ".tiff", ".hdr", ".ktx2", ".webp")  # fmt: skip
MTL_MAPS = ("map_", "bump", "disp", "decal", "refl", "norm")


@dataclass(frozen=True)
class Source:
    """One input of the build: ``path`` (absolute), named ``name`` (relative, no suffix)."""

    name: str
    path: Path
    files: tuple[Path, ...]  # referenced files other than textures (.bin, .mtl, USD layers)
    textures: tuple[Path, ...]  # referenced image files

    @property
    def stem(self) -> str:
        return self.path.stem


def discover(patterns: tuple[str, ...], root: Path, exclude: tuple[Path, ...] = ()) -> list[Path]:
    """The mesh files under ``root`` matching any glob (``**`` and ``{a,b}`` allowed), sorted,
    leaving out anything under ``exclude`` (the output and cache folders). A folder given as it is
    stands for what it holds: a suture asset folder for its ``asset.usda``, any other folder for
    the asset folders and mesh files under it (as ``validate`` reads a folder)."""
    from wcmatch import glob  # deferred: only a build expands globs

    flags = glob.GLOBSTAR | glob.BRACE | glob.NODIR
    found: set[Path] = set()
    for pattern in patterns:
        folder = root / pattern
        if glob.is_magic(pattern, flags=flags):
            matches = glob.glob(pattern, flags=flags, root_dir=str(root))
        elif folder.is_dir():
            held = [folder] if is_asset_folder(folder) else folder_inputs(folder)
            matches = [p / ROOT if p.is_dir() else p for p in held]
        elif not (matches := glob.glob(pattern, flags=flags, root_dir=str(root))):
            raise InputError("no such file", folder)
        for m in matches:
            p = (root / m).resolve()
            if p.suffix.lower() in MESH_FORMATS and not any(p.is_relative_to(x) for x in exclude):
                found.add(p)
    if not found:
        raise UsageError(f"no mesh file matches {', '.join(patterns)} under {root}")
    return sorted(found)


def asset_names(paths: list[Path], root: Path) -> list[str]:
    """Each file's path relative to ``root`` without its suffix, a suture asset folder's
    ``asset.usda`` by its folder's (``chairs/oak``); files outside ``root`` relative to the folder
    they all lie in. Files sharing a name (``cube.stl``, ``cube.off``; ``oak/asset.usda``,
    ``oak.usda``) keep their suffix after an underscore (``cube_stl``, ``oak/asset_usda``); two
    inputs left with one name (one output folder) are a usage error naming both."""
    base = root.resolve()
    # an asset folder's asset.usda counts by its folder (its name is the folder's)
    outside = [p.parents[p.name == ROOT] for p in paths if not p.is_relative_to(base)]
    common = Path(os.path.commonpath(outside)) if outside else base
    rel = [p.relative_to(base if p.is_relative_to(base) else common) for p in paths]
    stems = [
        (r.parent if r.name == ROOT and r.parent.name else r.with_suffix("")).as_posix()
        for r in rel
    ]
    clash = {s for s in stems if stems.count(s) > 1}
    names = [
        f"{r.with_suffix('').as_posix()}_{r.suffix[1:].lower()}" if s in clash else s
        for s, r in zip(stems, rel, strict=True)
    ]
    first: dict[str, Path] = {}
    for name, p in zip(names, paths, strict=True):
        if name in first:
            raise UsageError(f"{first[name]} and {p} would both build into '{name}': rename one")
        first[name] = p
    return names


def source(path: Path, name: str) -> Source:
    """The input ``path`` with the files it references (missing ones are left for ingest to report)."""
    files, textures = references(path)
    return Source(name=name, path=path, files=tuple(files), textures=tuple(textures))


def input_bytes(src: Source) -> int:
    """Bytes of an input with every file it references (a missing one counts 0): the estimate of
    its work by which a build hands out its assets, the largest first, so that no large one is
    left to run alone at the end."""
    total = 0
    for p in (src.path, *src.files, *src.textures):
        try:
            total += p.stat().st_size
        except OSError:
            pass
    return total


def references(path: Path) -> tuple[list[Path], list[Path]]:
    """(referenced non-image files, referenced images) of a mesh file, each once, in file order."""
    ext = path.suffix.lower()
    if ext in (".gltf", ".glb"):
        refs = _gltf_refs(path)
    elif ext == ".obj":
        refs = _obj_refs(path)
    elif ext in USD_FORMATS:
        refs = _usd_refs(path)
    else:
        refs = ([], [])
    return _unique(refs[0]), _unique(refs[1])


def _unique(paths: list[Path]) -> list[Path]:
    return list(dict.fromkeys(p.resolve() for p in paths))


def _gltf_refs(path: Path) -> tuple[list[Path], list[Path]]:
    try:
        raw = path.read_bytes()
        if raw[:4] == b"glTF":
            (length,) = struct.unpack_from("<I", raw, 12)
            raw = raw[20 : 20 + length]
        doc = json.loads(raw)
    except (OSError, ValueError, struct.error):
        return [], []  # ingest reports what is wrong with it
    if not isinstance(doc, dict):
        return [], []

    def uris(key: str) -> list[Path]:
        items = doc.get(key) if isinstance(doc.get(key), list) else []
        out = []
        for item in items:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:") and ":" not in uri[:10]:
                out.append(path.parent / unquote(uri))
        return out

    return uris("buffers"), uris("images")


def _obj_refs(path: Path) -> tuple[list[Path], list[Path]]:
    libraries, images = [], []
    try:
        with path.open("rb") as f:
            for raw in f:
                if raw.startswith(b"mtllib"):
                    line = raw.decode(errors="replace").split("#", 1)[0]
                    libraries += [path.parent / n for n in line.split()[1:]]
    except OSError:
        return [], []
    for mtl in libraries:
        try:
            lines = mtl.read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in lines:
            parts = line.split("#", 1)[0].split()
            if len(parts) > 1 and parts[0].lower().startswith(MTL_MAPS):
                images.append(mtl.parent / parts[-1].replace("\\", "/"))
    return libraries, images


def _usd_refs(path: Path) -> tuple[list[Path], list[Path]]:
    from pxr import Tf, UsdUtils  # deferred: only USD inputs need USD to list their dependencies

    try:
        layers, assets, _ = UsdUtils.ComputeAllDependencies(str(path))
    except Tf.ErrorException:
        return [], []  # ingest reports what is wrong with it, for this asset alone
    files = [Path(layer.realPath) for layer in layers if layer.realPath and Path(layer.realPath) != path.resolve()]  # fmt: skip
    images = [Path(a) for a in assets if Path(a).suffix.lower() in IMAGE_SUFFIXES]
    files += [Path(a) for a in assets if Path(a).suffix.lower() not in IMAGE_SUFFIXES]
    return files, images
