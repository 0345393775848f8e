"""suture command-line interface (a thin click layer over suture.pipeline)."""
