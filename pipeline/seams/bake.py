"""Seam-aware padding: gutter texels filled through the Traveler's Map from the twin chart (not by
dilation), so engines that only filter bilinearly read the neighbour chart's content across a seam."""

from __future__ import annotations

import numpy as np
from suture.pipeline.render.scene import bilinear
from suture.pipeline.seams.measure import dilate
from suture.pipeline.seams.travelers import TravelersMap


def bake(
    texture: np.ndarray, travelers: TravelersMap, wrap=("repeat", "repeat"), dilate_rest: int = 2
) -> np.ndarray:
    """A copy of ``texture``: every security-border texel takes the (bilinear) value of its center
    carried into the twin chart; other gutter texels are dilated; chart texels are untouched."""
    h, w = texture.shape[:2]
    out = texture.astype(np.float32).copy()
    j, i = np.nonzero(travelers.seam >= 0)
    centers = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], 1)
    moved, _, _ = travelers.travel(centers)
    out[j, i] = bilinear(texture, moved, wrap)
    filled = travelers.inside | (travelers.seam >= 0)
    if dilate_rest:
        out = dilate(out, filled, dilate_rest)
    out[travelers.inside] = texture[travelers.inside]
    return out
