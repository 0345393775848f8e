"""Cage stage (thesis chapter 4): cage coordinates (MVC, GC, HC) and *Cages blending (``Rig``)."""

from suture.pipeline.cages.coords import gc_deform, green, harmonic, mean_value
from suture.pipeline.cages.rig import Binding, Cage, Deformed, Rig

__all__ = ["Binding", "Cage", "Deformed", "Rig", "gc_deform", "green", "harmonic", "mean_value"]
