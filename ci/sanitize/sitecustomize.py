"""Loaded at start-up by ci/sanitized (PYTHONPATH): ``suture._native`` comes from the file in
$SUTURE_NATIVE, the module built with AddressSanitizer and UBSan, instead of the installed one."""

import importlib.machinery
import importlib.util
import os
import sys


class _SanitizedNative:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name != "suture._native":
            return None
        loader = importlib.machinery.ExtensionFileLoader(name, os.environ["SUTURE_NATIVE"])
        return importlib.util.spec_from_file_location(name, loader.path, loader=loader)


if os.environ.get("SUTURE_NATIVE"):
    sys.meta_path.insert(0, _SanitizedNative)
