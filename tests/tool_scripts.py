"""The scripts of ``tools/`` and ``benchmarks/`` as modules, for their tests (neither folder is a
package)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str) -> ModuleType:
    """The script ``ROOT/<relative>`` (e.g. ``tools/osim_readiness.py``) imported as a module
    named after its stem."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
