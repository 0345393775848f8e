"""The path rules for USD inputs: every layer a file composes (sublayers, references, payloads,
in every variant) is checked before the stage is opened, so nothing outside the input's folder,
nothing missing and nothing but a regular file is read without leave."""

from __future__ import annotations

import os
import re
from pathlib import Path

from pxr import Ar, Sdf, Tf
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import input_folder, regular_file, resolve_ref


def tf_message(e: Exception) -> str:
    """The text of a pxr error (which cannot always be made a str: it may quote bytes that are
    not UTF-8)."""
    try:
        return str(e).strip()
    except UnicodeDecodeError:
        return "the file is not UTF-8 text"


def tf_problem(e: Exception, default: str = "USD error") -> str:
    """The last line of a pxr error without its source location ("Error in 'Fn' at line N in file
    F : 'text'" gives text)."""
    lines = [ln.strip() for ln in tf_message(e).splitlines() if ln.strip()]
    if not lines:
        return default
    m = re.match(r"Error in '.*?' at line \d+ in file \S+ : '?(.*?)'?$", lines[-1])
    return m.group(1) if m else lines[-1]


def _open_layer(identifier: str, source: Path) -> Sdf.Layer:
    try:
        layer = Sdf.Layer.FindOrOpen(identifier)
    except Tf.ErrorException as e:
        raise InputError(f"cannot open USD layer: {tf_problem(e, identifier)}", source) from None
    if layer is None:
        raise InputError(f"cannot open USD layer '{identifier}'", source)
    return layer


def checked_layers(
    path: Path, allow_external: bool, allow_missing: bool, warnings: list[str] | None
) -> list[Sdf.Layer]:
    """Opens ``path`` and the layers it composes, each by the path rules; returns them (keep them
    alive while the stage opens, so USD reuses them instead of reading the files again)."""
    path = Path(path)
    regular_file(path)
    root = input_folder(path)
    layers: list[Sdf.Layer] = []
    seen: set[str] = set()
    todo = [str(path)]
    while todo:
        identifier = todo.pop()
        if identifier in seen:
            continue
        seen.add(identifier)
        layer = _open_layer(identifier, path)
        layers.append(layer)
        # a .usdz package, or a layer inside one: relative paths stay inside the package
        packaged = "[" in layer.identifier or layer.GetFileFormat().IsPackage()
        for ref in sorted(layer.GetCompositionAssetDependencies()):
            if not ref:
                continue
            if packaged and not ref.startswith("/"):
                packed = layer.ComputeAbsolutePath(ref)
                if Ar.GetResolver().Resolve(packed):
                    todo.append(packed)
                elif not allow_missing:
                    raise MissingFile(
                        f"missing layer file '{ref}' (not in the package)", path, authored=ref
                    )
                continue
            folder = Path(os.path.dirname(layer.realPath)) if layer.realPath else root
            try:
                real = resolve_ref(
                    ref,
                    Path(layer.realPath or path),
                    "layer",
                    allow_external,
                    warnings,
                    folder,
                    root,
                )
            except MissingFile:
                if not allow_missing:
                    raise
                continue  # USD warns about it as it composes (core.diagnostics captures that)
            todo.append(str(real))
    return layers
