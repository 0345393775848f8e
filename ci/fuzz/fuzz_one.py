"""One target under atheris: ``python ci/fuzz/fuzz_one.py TARGET [libFuzzer arguments]``."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import atheris
import suture.pipeline.cages.rig
import suture.pipeline.core.images
import suture.pipeline.ingest
import suture.pipeline.seams.sidecar  # noqa: F401

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harnesses import TARGETS  # noqa: E402


def _instrument_suture() -> int:
    """Coverage for suture's own functions (its editable install loads modules past atheris'
    import hook, and instrumenting everything loaded takes minutes)."""
    done = 0
    for name, module in list(sys.modules.items()):
        if not name.startswith("suture."):
            continue
        for obj in list(vars(module).values()):
            funcs = [obj] if inspect.isfunction(obj) else []
            if inspect.isclass(obj) and obj.__module__ == name:
                funcs = [v for v in vars(obj).values() if inspect.isfunction(v)]
            for f in funcs:
                if f.__module__ == name:
                    atheris.instrument_func(f)
                    done += 1
    return done


_instrument_suture()
target = TARGETS[sys.argv[1]]
if target.mutator is None:
    atheris.Setup([sys.argv[0], *sys.argv[2:]], target.run)
else:
    atheris.Setup([sys.argv[0], *sys.argv[2:]], target.run, custom_mutator=target.mutator)
atheris.Fuzz()
