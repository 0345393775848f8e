"""``suture build``: many assets through a pipeline of stages, each (asset, stage) cached by a hash
of what it reads, run on a local process pool or Dask distributed. The entry point is
``build.stage.build(BuildOptions)``."""

from suture.pipeline.build.config import BuildOptions, Override, load_config
from suture.pipeline.build.result import (
    AssetOutcome,
    BuildFailed,
    BuildResult,
    Failure,
    StageOutcome,
)

__all__ = ["AssetOutcome", "BuildFailed", "BuildOptions", "BuildResult", "Failure", "Override", "StageOutcome", "load_config"]  # fmt: skip
