"""Shared core: the asset model, errors, topology, staged file output and USD helpers."""
