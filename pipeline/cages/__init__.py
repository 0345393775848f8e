"""Cage stage (thesis chapter 4): cage coordinates (MVC, GC, HC) and *Cages blending (``Rig``)."""

from suture.pipeline.cages.coords import gc_deform, green, harmonic, mean_value
from suture.pipeline.cages.rig import Binding, Cage, Deformed, Rig
from suture.pipeline.cages.shapes import box_cage

__all__ = [
    "Binding",
    "Cage",
    "Deformed",
    "Rig",
    "box_cage",
    "gc_deform",
    "green",
    "harmonic",
    "mean_value",
]
