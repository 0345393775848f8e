"""Continuity Mapping (thesis chapter 3). So far: seam pairing and the seam transformations of
Eq. 7, the Traveler's Map raster, and the cross-seam discontinuity measure; Sewing the Seams and
the sampler are later work (issue 3)."""

from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.sewing import ContinuityMap

__all__ = ["ContinuityMap", "SeamPairs", "seam_pairs"]
