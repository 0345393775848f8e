"""suture.pipeline: the asset-pipeline library, one module per stage over a shared core.

Importing it registers suture's USD schema plugin, which must happen before
the USD schema registry is first used.
"""

from suture.pipeline.core.schemas import register as _register_schemas

_register_schemas()

__version__ = "0.1.0"
