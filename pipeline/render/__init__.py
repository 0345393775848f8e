"""Render stage (thesis 5.3-5.4): an Embree ray tracer (reference mode) and I-Render on top of it."""

from suture.pipeline.render.camera import Camera, framed, look_at
from suture.pipeline.render.irender import render_irender, render_reference
from suture.pipeline.render.output import heat, metrics
from suture.pipeline.render.scene import RenderScene
from suture.pipeline.render.trace import Evaluator, Samples, Settings, shade

__all__ = [
    "Camera",
    "Evaluator",
    "RenderScene",
    "Samples",
    "Settings",
    "framed",
    "heat",
    "look_at",
    "metrics",
    "render_irender",
    "render_reference",
    "shade",
]
