"""pxr's diagnostics (Tf warnings and status messages) captured instead of printed to stderr.

While ``captured()`` is open, a ``UsdUtils.CoalescingDiagnosticDelegate`` receives what USD posts
(``Warning: in _ReportErrors ...`` from composition, ``_EnqueueDependency`` from dependency walks,
from any thread); on exit they are in the list it yielded, cleaned of pxr's namespace and object
addresses so that the same input gives the same messages, repeats dropped. Delegates are
process-wide: a block sees what every thread posted while it was open, and nested blocks each see
everything posted inside them.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

_NAMESPACE = re.compile(r"pxrInternal_v\d+_\d+(_\d+)?__pxrReserved__::")
_ADDRESS = re.compile(r"\s*<0x[0-9a-fA-F]+>")


@dataclass(frozen=True)
class Diagnostic:
    """One message USD posted."""

    kind: str  # TF_DIAGNOSTIC_WARNING_TYPE, TF_DIAGNOSTIC_STATUS_TYPE, ...
    message: str
    source: str  # the pxr function that posted it, e.g. UsdStage::_ReportErrors

    def __str__(self) -> str:
        return self.message

    @property
    def warning(self) -> str:
        """As a suture warning line (an asset's or a result's ``warnings``)."""
        return f"USD: {self.message}"


def _clean(text: str) -> str:
    return _ADDRESS.sub("", _NAMESPACE.sub("", text)).strip()


@contextmanager
def captured() -> Iterator[list[Diagnostic]]:
    """Collects USD's diagnostics posted inside the block (nothing reaches stderr) into the list it
    yields, filled when the block ends."""
    from pxr import UsdUtils  # deferred: only for a block (its module imports zipfile)

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    found: list[Diagnostic] = []
    try:
        yield found
    finally:
        seen = set()
        for d in delegate.TakeUncoalescedDiagnostics():
            item = Diagnostic(
                str(d.diagnosticCodeString), _clean(d.commentary), _clean(d.sourceFunction)
            )
            if item not in seen:
                seen.add(item)
                found.append(item)
        del delegate  # unregisters it
