"""Which OpenSim models the package can read, and what stops the others: one line per model.

Each ``.osim`` (files given, or every one under the folders given) is read planar
(``planar="strict"``), then, if that fails, projected on the sagittal plane (``"project"``),
built as an FCCF model, and its muscles read (``OsimMusclePaths``, their lengths at the default
pose): the line says how it was read, its bodies, coordinates and muscles, and what was held,
or the first error (file, joint, axis or constraint). Usage, from the repository root::

    PYTHONPATH=src python tools/osim_readiness.py MODEL.osim [FOLDER ...]

For example on OpenSim's models (https://github.com/opensim-org/opensim-models, Apache-2.0;
not shipped): ``PYTHONPATH=src python tools/osim_readiness.py opensim-models/Models``.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np


def readiness(path: Path) -> tuple[str, str]:
    """``(status, text)`` of one model: status ``planar``, ``projected``, ``no muscles``
    (kinematics and dynamics read, its muscles not) or ``refused``."""
    from fccf.bodies.osim import build_fccf_model, read_osim
    from fccf.exceptions import FccfError
    from musclealloc.muscles.osim import OsimMusclePaths

    last = None
    for planar in ("strict", "project"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fm = build_fccf_model(read_osim(path, planar=planar))
        except FccfError as exc:  # (the projected reading's error says what stops it)
            last = str(exc).removeprefix(f"{path}: ")
            continue
        how = "planar" if planar == "strict" else "projected"
        proj = fm.osim.projection
        held = f"; held {len(proj.held)}, folded {len(proj.folded)}" if proj is not None else ""
        coupled = f"; {len(fm.osim.coupled)} coupled" if fm.osim.coupled else ""
        size = (f"{len(fm.model.bodies)} bodies, {len(fm.coordinate_names)} coordinates"
                f"{held}{coupled}")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                paths = OsimMusclePaths(fm)
                vals = {c: np.array([fm.osim.coordinates[c].default_value])
                        for c in fm.coordinate_names}
                paths.lengths(vals)
        except FccfError as exc:  # (MuscleError too)
            return "no muscles", (f"read {how}: {size}; its muscles not: "
                                  f"{str(exc).removeprefix(f'{path}: ')}")
        return how, f"read {how}: {size}, {len(paths.muscles)} muscles"
    return "refused", f"projected: {last}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", type=Path, help=".osim files or folders")
    args = ap.parse_args(argv)
    models = []
    for p in args.paths:
        if not p.exists():
            print(f"{p}: no such file or folder", file=sys.stderr)
            return 2
        models += sorted(p.rglob("*.osim")) if p.is_dir() else [p]
    if not models:
        print("no .osim files found", file=sys.stderr)
        return 2
    counts: dict[str, int] = {}
    for m in models:
        status, text = readiness(m)
        counts[status] = counts.get(status, 0) + 1
        print(f"{status:<11} {m}: {text}")
    print(", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {len(models)} models")
    return 0


if __name__ == "__main__":
    sys.exit(main())
