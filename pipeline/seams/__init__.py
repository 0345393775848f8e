"""Continuity Mapping (thesis chapter 3): seam pairs and Eq. 7's transformations (``pairs``), the
Traveler's Map (``travelers``), Sewing the Seams' per-cell triangle table (``table``) and its sampler
(``sewing.ContinuityMap``), the sidecar files (``sidecar``) and ``seams build`` (``stage``), the
seam-aware bake, the cross-seam measure, overlapping charts (3.7) and Gray-Scott in texture space."""

from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.sewing import ContinuityMap

__all__ = ["ContinuityMap", "SeamPairs", "seam_pairs"]
