"""Profiles: which rules run beyond the defaults, with which severities and thresholds."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    extend_select: tuple[str, ...] = ()
    severity: dict = field(default_factory=dict)  # selector -> error|warning|info|off
    thresholds: dict = field(default_factory=dict)
    warnings_are_errors: bool = False


PROFILES = {
    p.name: p
    for p in (
        Profile(
            "default", "every rule that needs no extra input; USD, glTF and suture's own checks"
        ),
        Profile(
            "web",
            "glTF delivery: textures at most 4096 texels a side and power-of-two sides",
            severity={"texture/non-power-of-two": "warning"},
            thresholds={"max-texture-size": 4096},
        ),
        Profile(
            "film",
            "film assets: every textured mesh carries a continuity map; textures up to 16384",
            extend_select=("suture/continuity-map-present",),
            thresholds={"max-texture-size": 16384},
        ),
        Profile(
            "strict",
            "every rule, and warnings count as errors",
            extend_select=("ALL",),
            warnings_are_errors=True,
        ),
    )
}
