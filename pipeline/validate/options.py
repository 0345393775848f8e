"""The validate stage's options: profile, rule selection, thresholds, fixes, golden renders, jobs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from suture.pipeline import ingest
from suture.pipeline.core.errors import OptionError
from suture.pipeline.validate import rules as _rules  # noqa: F401 - registers every rule (known)
from suture.pipeline.validate.findings import SEVERITIES
from suture.pipeline.validate.profiles import PROFILES
from suture.pipeline.validate.registry import known

# name -> (default, what it bounds); profiles and ``thresholds`` override them
THRESHOLDS = {
    "max-texture-size": (8192, "texels: a texture with a longer side is reported"),
    "texel-density-ratio": (4.0, "a mesh whose texels per metre differ from the asset's median by more than this factor"),
    "scale-min-m": (0.001, "metres: an asset whose largest side is shorter is implausibly small"),
    "scale-max-m": (1000.0, "metres: an asset whose largest side is longer is implausibly large"),
    "normal-tolerance": (1e-3, "how far a normal's length may be from 1"),
    "seam-bilinear-rms": (8.0, "0-255: RMS cross-seam difference of plain bilinear filtering"),
    "seam-map-max": (0.5, "0-255: largest cross-seam difference through the continuity map"),
    "cage-weight-sum": (1e-6, "how far a point's cage weights may sum from 1"),
    "cage-jump": (3.0, "a cage-border edge's weight change per length over the median edge's"),
    "cage-samples": (4096, "points sampled per bound mesh"),
    "flip-mean": (0.005, "mean FLIP error against the golden image"),
    "flip-tile": (0.05, "largest mean FLIP of a 16x16-pixel tile against the golden image"),
    "golden-size": (256, "pixels: side of the golden renders"),
}  # fmt: skip
LEVELS = (*SEVERITIES, "off")


def _bad(option: str, problem: str) -> OptionError:
    return OptionError("ValidateOptions", option, problem)


@dataclass(frozen=True)
class ValidateOptions:
    profile: str = "default"
    select: tuple[str, ...] | None = None  # replaces the profile's selection (ruff's select)
    extend_select: tuple[str, ...] = ()
    ignore: tuple[str, ...] = ()
    severity: tuple[tuple[str, str], ...] = ()  # (selector, error|warning|info|off)
    thresholds: tuple[tuple[str, float], ...] = ()
    golden: Path | None = None  # folder of golden renders: enables the render rules
    update_golden: bool = False  # write the golden renders instead of comparing
    fix: bool = False  # write the fixers' changes into a fix layer over each USD input
    dry_run: bool = False  # with fix: report the changes, write nothing
    force: bool = False  # replace an existing fix layer
    meters_per_unit: float | None = None  # what the metersPerUnit fixer authors
    up_axis: str | None = None  # what the upAxis fixer authors
    jobs: int = 1  # worker processes
    max_warnings: int | None = None  # more warnings than this fail the run
    pictures: bool = False  # thumbnails, golden comparison, cluster, influence and seam pictures
    read: ingest.ReadOptions = ingest.ReadOptions(allow_missing=True)  # a missing file: a finding

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise _bad("profile", f"must be one of {', '.join(PROFILES)}, not '{self.profile}'")
        for name in ("select", "extend_select", "ignore"):
            for s in getattr(self, name) or ():
                if not known(s):
                    raise _bad(name, f"names no rule or category: '{s}'")
        for s, level in self.severity:
            if not known(s):
                raise _bad("severity", f"names no rule or category: '{s}'")
            if level not in LEVELS:
                raise _bad("severity", f"of {s} must be one of {', '.join(LEVELS)}, not '{level}'")
        for name, value in self.thresholds:
            if name not in THRESHOLDS:
                raise _bad("thresholds", f"has no '{name}' (choose from {', '.join(THRESHOLDS)})")
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not (math.isfinite(value) and value > 0)
            ):
                raise _bad("thresholds", f"{name} must be a positive number, not {value!r}")
        if not 1 <= self.jobs <= 256:
            raise _bad("jobs", f"must be 1..256, not {self.jobs}")
        if self.max_warnings is not None and self.max_warnings < 0:
            raise _bad("max_warnings", f"must be 0 or more, not {self.max_warnings}")
        if self.up_axis is not None and self.up_axis not in ("Y", "Z"):
            raise _bad("up_axis", f"must be Y or Z, not '{self.up_axis}'")
        if self.meters_per_unit is not None and not (
            math.isfinite(self.meters_per_unit) and self.meters_per_unit > 0
        ):
            raise _bad("meters_per_unit", f"must be a positive number, not {self.meters_per_unit}")
        if self.dry_run and not self.fix:
            raise _bad("dry_run", "only applies with fix")
        if self.update_golden and self.golden is None:
            raise _bad("update_golden", "needs the golden folder")

    def value(self, name: str) -> float:
        """A threshold: the options', else the profile's, else its default."""
        own = dict(self.thresholds)
        if name in own:
            return own[name]
        return PROFILES[self.profile].thresholds.get(name, THRESHOLDS[name][0])
