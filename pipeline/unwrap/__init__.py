"""Unwrap stage: xatlas multi-chart UV atlases (``atlas``), optionally with a baked 3D colour field
(``field``); ``stage.unwrap_asset`` runs it on an asset folder."""

from suture.pipeline.unwrap.atlas import AtlasStats, stretch, unmirror, unwrap_mesh
from suture.pipeline.unwrap.field import bake_field, field_colors

__all__ = ["AtlasStats", "bake_field", "field_colors", "stretch", "unmirror", "unwrap_mesh"]
