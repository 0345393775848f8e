"""render rules: the asset rendered (reference mode, the renderer's fixed sample hashes, its camera
or the iso view) against a golden image, by mean and per-tile FLIP (OpenImageIO's)."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.images import read_image, write_image
from suture.pipeline.validate.findings import Issue
from suture.pipeline.validate.pictures import png
from suture.pipeline.validate.registry import rule

TILE = 16  # pixels
SAMPLES = 8  # shadow and AO samples of a golden render


def tile_means(values: np.ndarray, tile: int = TILE) -> np.ndarray:
    """Mean of each tile x tile block (edge blocks smaller)."""
    h, w = values.shape
    rows = np.add.reduceat(values, np.arange(0, h, tile), axis=0)
    sums = np.add.reduceat(rows, np.arange(0, w, tile), axis=1)
    ch = np.diff(np.r_[np.arange(0, h, tile), h])[:, None]
    cw = np.diff(np.r_[np.arange(0, w, tile), w])[None, :]
    return sums / (ch * cw)


def golden_path(s):
    return s.options.golden / f"{s.key}.exr"


@rule("render/golden", "error",
      "the asset's render matches its golden image: mean FLIP at most flip-mean "
      "(0.005) and no 16x16 tile's mean FLIP above flip-tile (0.05)",
      needs=lambda s: s.options.golden is not None and (s.kind != "usd" or s.asset is not None))  # fmt: skip
def golden(s):
    from suture.pipeline import render  # deferred: start-up, for --golden only

    size = int(s.options.value("golden-size"))
    image = s.tools.render(s.file, size, SAMPLES)
    path = golden_path(s)
    s.pictures["render"] = png(image)
    if s.options.update_golden:
        write_image(path, image, "float")
        s.notes["golden"] = {"path": str(path), "updated": True}
        return []
    if not path.is_file():
        return [
            Issue(
                f"no golden image {path} (update the golden images to write it)",
                str(path),
                "missing",
            )
        ]
    try:
        ref = read_image(path)
    except InputError as e:
        return [Issue(f"unreadable golden image: {e.problem}", str(path), "unreadable")]
    s.pictures["golden"] = png(ref)
    if ref.shape[:2] != image.shape[:2]:
        return [
            Issue(
                f"golden image is {ref.shape[1]}x{ref.shape[0]}, the render {size}x{size}",
                str(path),
                "size",
            )
        ]
    m = render.metrics(ref[..., :4] if ref.shape[2] >= 4 else ref, image)
    tiles = tile_means(m["flip_map"])
    worst = float(tiles.max())
    s.pictures["flip"] = png(render.heat(m["flip_map"]), srgb=False)
    s.notes["golden"] = {"path": str(path), "updated": False, "mean_flip": round(m["mean_flip"], 6),
                         "tile_flip": round(worst, 6)}  # fmt: skip
    mean_limit, tile_limit = s.options.value("flip-mean"), s.options.value("flip-tile")
    if m["mean_flip"] <= mean_limit and worst <= tile_limit:
        return []
    j, i = np.unravel_index(int(tiles.argmax()), tiles.shape)
    return [Issue(f"differs from the golden image: mean FLIP {m['mean_flip']:.4g} (limit {mean_limit:g}), "
                  f"worst tile {worst:.4g} (limit {tile_limit:g}) at pixel ({i * TILE}, {j * TILE})",
                  str(path), "changed")]  # fmt: skip
