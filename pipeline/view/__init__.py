"""The web viewer (``suture view``): one self-contained HTML page of an asset whose fragment shader
samples the continuity maps (a GLSL port of ``seams.ContinuityMap``'s sampler, ``web/sewing.glsl``),
with plain bilinear and the baked texture beside it; ``pack`` lays the sewing tables out as WebGL2
textures (``schemas/continuity_map_gpu.md``); ``stage`` writes or serves the page."""

from suture.pipeline.view.pack import pack_map
from suture.pipeline.view.page import BUNDLE, build_page, rgba8
from suture.pipeline.view.serve import page_server

__all__ = ["BUNDLE", "build_page", "pack_map", "page_server", "rgba8"]
