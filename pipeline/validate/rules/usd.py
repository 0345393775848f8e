"""usd rules: every ``pxr.UsdValidation`` validator as a rule (``usdGeomValidators:StageMetadataChecker``
is ``usd/geom/stage-metadata-checker``; its error names are the codes below it), suture's primvar
size check, and the diagnostics USD posted while the input was read and checked."""

from __future__ import annotations

import os
import re
from collections import defaultdict
from pathlib import Path

import numpy as np
from pxr import UsdGeom, UsdValidation
from suture.pipeline.validate.findings import Change, Issue
from suture.pipeline.validate.registry import Rule, add, rule

_TYPES = {
    UsdValidation.ValidationErrorType.Error: "error",
    UsdValidation.ValidationErrorType.Warn: "warning",
    UsdValidation.ValidationErrorType.Info: "info",
}


def rule_id(validator_name: str) -> str:
    """``usdShadeValidators:MaterialBindingApiAppliedValidator`` -> ``usd/shade/material-binding-api-applied-validator``."""
    plugin, _, name = validator_name.partition(":")
    short = re.sub(r"^usd|Validators?$|Validation$", "", plugin).lower() or "core"
    kebab = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "-", name).lower()
    return f"usd/{short}/{kebab}"


def _site(site, base: Path) -> str:
    """A prim or property path, else the layer (relative to the input's folder)."""
    if site.IsProperty() and site.GetProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim() and site.GetPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    if layer:
        ident = layer.identifier
        return os.path.relpath(ident, base) if os.path.isabs(ident) else ident
    return ""


def validation_errors(s) -> dict[str, list]:
    """The errors of every selected UsdValidation validator on the input's stage, by validator
    name (all validators run in one pass, once per input)."""
    if "usd-validation" not in s.notes:
        chosen = [v for rid, v in VALIDATORS.items() if rid in s.selected]
        grouped = defaultdict(list)
        if chosen:
            for e in UsdValidation.ValidationContext(chosen).Validate(s.stage):
                v = e.GetValidator()
                grouped[rule_id(v.GetMetadata().name) if v else ""].append(e)
        s.notes["usd-validation"] = grouped
    return s.notes["usd-validation"]


def _validator_check(rid: str):
    def check(s):
        base = s.file.parent
        issues = []
        for e in validation_errors(s).get(rid, []):
            sites = sorted({_site(x, base) for x in e.GetSites()} - {""})
            issues.append(
                Issue(
                    e.GetMessage(), ", ".join(sites), e.GetName(), _TYPES.get(e.GetType(), "info")
                )
            )
        return sorted(issues, key=lambda i: (i.code, i.location, i.message))

    return check


def _metadata_fixer(s, findings):
    """defaultPrim: the first root prim; metersPerUnit and upAxis: the values the options give."""
    out = []
    for f in findings:
        if f.code == "MissingDefaultPrim":
            roots = [p for p in s.stage.GetPseudoRoot().GetChildren() if p.IsDefined()]
            if roots:
                name = roots[0].GetName()
                out.append((Change(f.rule, "/", f"defaultPrim = {name}"),
                            lambda fix, n=name: fix.set_metadata("defaultPrim", n)))  # fmt: skip
        elif f.code == "MissingMetersPerUnitMetadata" and s.options.meters_per_unit:
            mpu = s.options.meters_per_unit
            out.append((Change(f.rule, "/", f"metersPerUnit = {mpu:g}"),
                        lambda fix, v=mpu: UsdGeom.SetStageMetersPerUnit(fix.stage, v)))  # fmt: skip
        elif f.code == "MissingUpAxisMetadata" and s.options.up_axis:
            out.append(up_axis_fix(f.rule, s.options.up_axis))
    return out


def up_axis_fix(rule_name: str, axis: str):
    return (Change(rule_name, "/", f"upAxis = {axis}"),
            lambda fix: UsdGeom.SetStageUpAxis(fix.stage, axis))  # fmt: skip


FIXERS = {
    "usd/core/stage-metadata-checker": _metadata_fixer,
    "usd/geom/stage-metadata-checker": _metadata_fixer,
}
VALIDATORS = {}
for _v in sorted(
    UsdValidation.ValidationRegistry().GetOrLoadAllValidators(), key=lambda v: v.GetMetadata().name
):
    _meta = _v.GetMetadata()
    _rid = rule_id(_meta.name)
    VALIDATORS[_rid] = _v
    add(Rule(_rid, "error", f"{_meta.name}: {' '.join(_meta.doc.split())}",
             _validator_check(_rid), ("usd",), fixer=FIXERS.get(_rid)))  # fmt: skip


@rule("usd/primvar-sizes", "error",
      "primvars whose values or indices disagree with their mesh's face, corner or point count",
      ("usd",))  # fmt: skip
def primvar_sizes(s):
    out = []
    for prim in s.stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        counts = mesh.GetFaceVertexCountsAttr().Get() or []
        points = mesh.GetPointsAttr().Get() or []
        if not all(hasattr(v, "__len__") for v in (counts, points)):
            continue  # values of an unknown type or shape: geometry/topology reports them
        expected = {
            "uniform": len(counts),
            "faceVarying": int(np.sum(counts)) if len(counts) else 0,
            "vertex": len(points),
            "varying": len(points),
            "constant": 1,
        }
        for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithValues():
            interp = pv.GetInterpolation()
            want = expected.get(interp)
            if want is None:
                continue
            values = pv.Get()
            n = len(values) if hasattr(values, "__len__") and not isinstance(values, str) else 1
            n //= max(pv.GetElementSize(), 1) if interp != "constant" else 1
            where = f"{prim.GetPath()}.{pv.GetName()}"
            if pv.IsIndexed():
                idx = np.asarray(pv.GetIndices())
                if len(idx) != want:
                    out.append(Issue(f"{len(idx)} indices for {want} {interp} elements", where))
                elif len(idx) and (idx.min() < 0 or idx.max() >= n):
                    out.append(Issue(f"index out of range ({n} values)", where))
            elif interp != "constant" and n != want:
                out.append(Issue(f"{n} values for {want} {interp} elements", where))
    return sorted(out, key=lambda i: i.location)


@rule("usd/asset-model", "error",
      "suture reads the stage into its asset model (meshes, materials, textures by the path rules); "
      "the rules that need it do not run when it cannot", ("usd",))  # fmt: skip
def asset_model(s):
    return [] if s.asset is not None else [Issue(f"suture cannot read it: {s.asset_problem}")]


def _code(kind: str) -> str:
    """TF_DIAGNOSTIC_WARNING_TYPE -> warning."""
    return kind.removeprefix("TF_DIAGNOSTIC_").removesuffix("_TYPE").lower()


def _repeats(d, errors: list[str]) -> bool:
    """Whether a diagnostic says what a UsdValidation error already says (a composition error
    is posted as a warning too, an unresolvable dependency as ``_EnqueueDependency``'s)."""
    if any(e and e in d.message for e in errors):
        return True
    asset = re.search(r"computed asset path @([^@]+)@", d.message)
    return bool(asset) and any(f"'{asset.group(1)}'" in e for e in errors)


@rule("usd/diagnostics", "warning",
      "warnings USD posted while the input was opened and validated (unresolved references and "
      "sublayers, composition errors), captured instead of printed; those a usd rule reports "
      "already are dropped", ("usd",), last=True)  # fmt: skip
def diagnostics(s):
    errors = [e.GetMessage().rstrip(".") for found in validation_errors(s).values() for e in found]
    return [
        Issue(d.message, d.source, _code(d.kind), "info" if "STATUS" in d.kind else None)
        for d in s.diagnostics
        if not _repeats(d, errors)
    ]
