"""The view stage: ``view_asset`` writes the self-contained viewer page of an asset (``page``);
``serve`` hands it to a browser from 127.0.0.1."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from suture.pipeline import ingest
from suture.pipeline.core.errors import OptionError
from suture.pipeline.core.results import INTERNAL, OMIT_NONE, Result
from suture.pipeline.core.staging import check_writable, publish
from suture.pipeline.view.page import MeshView, build_page


@dataclass(frozen=True)
class ViewOptions:
    uv_set: str = "st"
    baked: Path | None = (
        None  # folder of MESH.png baked textures; default: ASSET/../baked if it exists
    )
    force: bool = False  # replace an existing page

    def __post_init__(self) -> None:
        if not self.uv_set:
            raise OptionError("ViewOptions", "uv_set", "must name a UV set")


@dataclass(frozen=True)
class ViewResult(Result):
    output: Path | None = field(metadata=OMIT_NONE)
    bytes: int
    meshes: list[MeshView]
    page: bytes = field(default=b"", metadata=INTERNAL, repr=False)


def view_asset(asset: Path, out: Path | None, options: ViewOptions = ViewOptions()) -> ViewResult:
    """The viewer page of ``asset`` (an asset folder or a mesh file), written to ``out`` when given."""
    asset = Path(asset)
    if out is not None:
        check_writable(Path(out), options.force)
    model = ingest.load(asset)
    baked = options.baked
    if baked is None:
        guess = (asset if asset.is_dir() else asset.parent).parent / "baked"
        baked = guess if guess.is_dir() else None
    page, views = build_page(asset, model, options.uv_set, baked)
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
