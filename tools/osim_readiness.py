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


def readiness(path: Path) -> tuple[str, str]:
    """``(status, text)`` of one model: status ``planar``, ``projected``, ``partial`` (read,
    some of its muscles not: each muscle then read alone, those that fail named), ``no muscles``
    (kinematics and dynamics read, none of its muscles) or ``refused``."""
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
                paths.lengths({})  # (one frame at the defaults)
        except FccfError as exc:  # (MuscleError too)
            first = str(exc).removeprefix(f"{path}: ")
            read, failed = _muscles_one_by_one(fm, path)
            if not read:
                return "no muscles", f"read {how}: {size}; its muscles not: {first}"
            return "partial", (
                f"read {how}: {size}; {len(read)} of {len(read) + len(failed)} muscles read, "
                f"not {', '.join(failed)} (leave them out: [osim] exclude_muscles): {first}")
        return how, f"read {how}: {size}, {len(paths.muscles)} muscles"
    return "refused", f"projected: {last}"


def _muscles_one_by_one(fm: object, path: Path) -> tuple[list[str], list[str]]:
    """The model's muscles that read alone and those that do not (names)."""
    from fccf.exceptions import FccfError
    from musclealloc.muscles.osim import OsimMusclePaths, read_osim_muscles

    fs = fm.osim.model_set("ForceSet")
    objects = fs.find("objects") if fs is not None else None
    names = [el.get("name", "") for el in (objects if objects is not None else ())
             if isinstance(el.tag, str) and el.tag.endswith("Muscle")]
    read, failed = [], []
    for name in names:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                muscles = read_osim_muscles(fm, names=[name])
                OsimMusclePaths(fm, muscles).lengths({})
        except FccfError:
            failed.append(name)
            continue
        if muscles:  # (a muscle turned off is neither)
            read.append(name)
    return read, failed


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
