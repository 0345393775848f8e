"""Continuity Mapping (thesis chapter 3): seam pairs and Eq. 7's transformations (``pairs``), the
Traveler's Map (``travelers``), Sewing the Seams' per-cell triangle table (``table``) and its sampler
(``sewing.ContinuityMap``), the sidecar files (``sidecar``), texel utilities (``texels``), the
seam-aware bake, the cross-seam measure, overlapping charts (3.7) and Gray-Scott in texture space;
``stage`` runs them on an asset folder."""

from suture.pipeline.seams.bake import bake, bake_solved
from suture.pipeline.seams.baked import unbaked
from suture.pipeline.seams.measure import (
    discontinuity,
    discontinuity_summary,
    edge_differences,
    measure_texture,
)
from suture.pipeline.seams.overlap import overlapping_charts
from suture.pipeline.seams.pairs import SeamPairs, seam_pairs
from suture.pipeline.seams.sewing import ContinuityMap
from suture.pipeline.seams.sidecar import StoredMap, source_hashes, stored_map, table_sources
from suture.pipeline.seams.texels import coverage, dilate, sample_points
from suture.pipeline.seams.travelers import TravelersMap

__all__ = [
    "ContinuityMap",
    "SeamPairs",
    "StoredMap",
    "TravelersMap",
    "bake",
    "bake_solved",
    "coverage",
    "dilate",
    "discontinuity",
    "discontinuity_summary",
    "edge_differences",
    "measure_texture",
    "overlapping_charts",
    "sample_points",
    "seam_pairs",
    "source_hashes",
    "stored_map",
    "table_sources",
    "unbaked",
]
