"""Validate: every pxr.UsdValidation validator, plus primvar sizes no validator checks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdValidation
from suture.pipeline.core.layers import root_layer_path
from suture.pipeline.core.results import Result
from suture.pipeline.core.usd_read import open_stage


@dataclass(frozen=True)
class ValidateResult(Result):
    file: Path  # the root layer validated
    ok: bool
    usd_validation: tuple[str, ...]  # error findings of pxr.UsdValidation's validators
    primvar_sizes: tuple[str, ...]  # primvars whose length disagrees with their mesh

    @property
    def errors(self) -> tuple[str, ...]:
        return self.usd_validation + self.primvar_sizes


def usd_validation_errors(stage: Usd.Stage) -> list[str]:
    """Errors (not warnings) from all registered validators, sorted (their order is not stable)."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    out = []
    for e in errors:
        if e.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        sites = sorted(
            str(s.GetPrim().GetPath()) if s.GetPrim() else str(s.GetLayer().identifier)
            for s in e.GetSites()
            if s.IsValid()
        )
        v = e.GetValidator()
        who = f"{v.GetMetadata().name} " if v else ""
        out.append(
            f"{who}{e.GetName()}: {e.GetMessage()}" + (f" ({', '.join(sites)})" if sites else "")
        )
    return sorted(out)


def primvar_size_errors(stage: Usd.Stage) -> list[str]:
    """Uniform/faceVarying/vertex primvars whose length (or indices) disagree with the mesh."""
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        counts = mesh.GetFaceVertexCountsAttr().Get() or []
        points = mesh.GetPointsAttr().Get() or []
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
                    out.append(f"{where}: {len(idx)} indices for {want} {interp} elements")
                elif len(idx) and (idx.min() < 0 or idx.max() >= n):
                    out.append(f"{where}: index out of range ({n} values)")
            elif interp != "constant" and n != want:
                out.append(f"{where}: {n} values for {want} {interp} elements")
    return sorted(out)


def validate_asset(path: Path) -> ValidateResult:
    """The validation report of a USD file or asset folder."""
    root = root_layer_path(path)
    stage = open_stage(root)
    usd = usd_validation_errors(stage)
    sizes = primvar_size_errors(stage)
    return ValidateResult(
        file=root, ok=not usd and not sizes, usd_validation=tuple(usd), primvar_sizes=tuple(sizes)
    )
