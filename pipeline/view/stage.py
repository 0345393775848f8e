"""The view stage: ``view_asset`` writes the self-contained viewer page of an asset (``page``);
``serve`` hands it to a browser from 127.0.0.1; ``report_pages`` writes one page per input of a
validate run into a folder the HTML report links."""

from __future__ import annotations

import dataclasses
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError, OptionError, UsageError
from suture.pipeline.core.layers import root_layer_path
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.results import INTERNAL, OMIT_NONE, Result
from suture.pipeline.core.staging import check_writable, publish, staged_dir
from suture.pipeline.core.usd_instances import mesh_prims
from suture.pipeline.core.usd_read import open_stage
from suture.pipeline.view.page import MeshView, build_page


@dataclass(frozen=True)
class ViewOptions:
    uv_set: str = "st"
    baked: Path | None = (
        None  # folder of MESH.png baked textures; default: ASSET/../baked if it exists
    )
    force: bool = False  # replace an existing page
    read: ReadOptions = ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        if not self.uv_set:
            raise OptionError("ViewOptions", "uv_set", "must name a UV set")


@dataclass(frozen=True)
class ViewResult(Result):
    output: Path | None = field(metadata=OMIT_NONE)
    bytes: int
    meshes: list[MeshView]
    page: bytes = field(default=b"", metadata=INTERNAL, repr=False)


USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def cage_influence(path: Path, read: ReadOptions = ReadOptions()) -> dict[str, np.ndarray]:
    """The cage binding's boundary weight b (thesis Eq. 10, Fig. 50's influence map) of each bound
    mesh of the asset at ``path``, by prim path; empty for an asset without cage bindings."""
    path = Path(path)
    root = root_layer_path(path)
    if root.suffix.lower() not in USD_SUFFIXES:
        return {}
    stage = open_stage(root, None, read)
    if not any("SutureCageBindingAPI" in p.GetAppliedSchemas() for p, _ in mesh_prims(stage)):
        return {}  # as load_bindings would say; the cage stage (trimesh, manifold3d: 1 s) not imported
    from suture.pipeline.cages import stage as cages_stage  # deferred: a bound asset only

    try:
        _, bindings = cages_stage.load_bindings(stage)
    except UsageError:  # no binding
        return {}
    return {str(prim.GetPath()): b for prim, _, _, _, _, b in bindings}


def view_asset(asset: Path, out: Path | None, options: ViewOptions = ViewOptions()) -> ViewResult:
    """The viewer page of ``asset`` (an asset folder or a mesh file), written to ``out`` when given."""
    asset = Path(asset)
    if out is not None:
        check_writable(Path(out), options.force)
    model = ingest.load(asset, options.read)
    baked = options.baked
    if baked is None:
        guess = (asset if asset.is_dir() else asset.parent).parent / "baked"
        baked = guess if guess.is_dir() else None
    influence = cage_influence(asset, options.read)
    page, views = build_page(asset, model, options.uv_set, baked, influence, options.read)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(page)
            publish(tmp, out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return ViewResult(out, len(page), views, page)


@dataclass(frozen=True)
class ReportPage:
    """The viewer page of one input of a report: ``href`` relative to the report's folder, or why
    there is none."""

    input: str
    href: str | None
    problem: str | None = None


def report_pages(
    inputs: list[str], folder: Path, options: ViewOptions = ViewOptions()
) -> list[ReportPage]:
    """One viewer page per input (``NN-NAME.html``) into ``folder``, which is written whole (staged,
    replaced only with ``options.force``); an input the viewer cannot show (no meshes, unreadable)
    gets its problem instead. ``href`` is ``FOLDER_NAME/NN-NAME.html``."""
    folder = Path(folder)
    width = len(str(max(len(inputs) - 1, 0)))
    pages = []
    with staged_dir(folder, options.force) as tmp:
        for i, name in enumerate(inputs):
            stem = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(name).name) or "input"
            file = f"{i:0{width}d}-{stem}.html"
            try:
                view_asset(Path(name), tmp / file, dataclasses.replace(options, force=False))
            except InputError as e:
                pages.append(ReportPage(name, None, e.problem))
                continue
            pages.append(ReportPage(name, f"{folder.name}/{file}"))
    return pages
