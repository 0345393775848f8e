"""suture.pipeline: the asset-pipeline library, one module per stage over a shared core."""
