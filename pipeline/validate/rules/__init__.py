"""The rules, one module per category; importing this package registers them all."""

from suture.pipeline.validate.rules import geometry, gltf, render, suture, texture, usd

__all__ = ["geometry", "gltf", "render", "suture", "texture", "usd"]
