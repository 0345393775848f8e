"""Codeless USD schema plugin and JSON Schemas shipped with suture."""
