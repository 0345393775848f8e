"""Cage stage (thesis chapter 4): cage coordinates (MVC, GC, HC); *Cages blending is later work."""

from suture.pipeline.cages.coords import gc_deform, green, harmonic, mean_value

__all__ = ["gc_deform", "green", "harmonic", "mean_value"]
