"""gltf rules: the Khronos glTF validator on glTF/GLB inputs and on the GLB suture would export from
a USD input, its codes and JSON pointers carried as the findings' codes and locations; and whether
suture can read a glTF input at all."""

from __future__ import annotations

import re
from functools import cache

from suture.pipeline.validate import khronos
from suture.pipeline.validate.findings import Issue
from suture.pipeline.validate.registry import rule


@cache
def installed() -> bool:
    return khronos.node_modules() is not None


def issues(report: dict | None, prefix: str = "") -> list[Issue]:
    """The validator's messages as issues, in its order."""
    if report is None:
        return []
    if "failure" in report:
        return [
            Issue(f"{prefix}the validator failed: {report['failure']}", "", "VALIDATOR_FAILURE")
        ]
    return [
        Issue(prefix + m["message"], m["pointer"], m["code"], khronos.SEVERITY[m["severity"]])
        for m in report["messages"]
    ]


@rule("gltf/khronos", "error",
      "the Khronos glTF validator's report of the file (codes as the validator names them)",
      ("gltf",), needs=lambda s: installed(), start=lambda s: s.queue_gltf(), early=True)  # fmt: skip
def validator_report(s):
    return issues(s.gltf_report)


@rule("gltf/export", "error",
      "the Khronos glTF validator's report of the GLB suture exports from the USD asset (but what "
      "it says of a texture missing from the asset, which texture/missing reports)",
      ("usd",), needs=lambda s: installed() and s.asset is not None,
      start=lambda s: s.queue_export())  # fmt: skip
def export_report(s):
    return [i for i in issues(s.exported_gltf_report, "in the exported GLB: ") if not _missing(i)]


_IMAGE_URI = re.compile(r"/images/\d+/uri")


def _missing(issue: Issue) -> bool:
    """Whether the validator speaks of an image the GLB names by URI: suture's GLB embeds every
    image but a missing one (kept by its path), so it is a texture texture/missing reports, and the
    validator's message quotes a temporary folder."""
    return issue.code in ("IO_ERROR", "URI_GLB") and bool(_IMAGE_URI.fullmatch(issue.location))


@rule("gltf/import", "error",
      "suture reads the file into its asset model (one without meshes or curves: an info)",
      ("gltf",))  # fmt: skip
def import_(s):
    if s.asset is None:
        return [Issue(f"suture cannot read it: {s.asset_problem}")]
    if not s.asset.meshes and not s.asset.curves:
        return [Issue("no meshes, points or lines: nothing for suture to ingest", "/",
                      "no-meshes", "info")]  # fmt: skip
    return []
