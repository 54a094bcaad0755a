"""The package's scaling against OpenSim's ScaleTool on any set of OpenSim models: one line each.

Each ``.osim`` (files given, or every one under the folders given) gets a manual scale of every
body (uniform, a factor in 0.9-1.1 drawn from the model's name: reproducible), 70 kg, scaled by
OpenSim's ScaleTool (``opensim``, in a process of its own) and by
:func:`musclealloc.scaling.scale_model`; the line gives how many numbers OpenSim's model file
has, how many are not in the package's (OpenSim's default FrameGeometry left out), the largest
relative difference of every number but the muscles' lengths ("geometry"), and of the muscles'
optimal fibre and tendon slack lengths (their paths' length ratios in the default pose: over
wrap objects and in projected models the package's differs, docs/osim.md), and the forces whose
lengths were not scaled. Usage, from the repository root (needs ``pip install -e ".[opensim]"``)::

    PYTHONPATH=src python tools/osim_scale_sweep.py MODEL.osim [FOLDER ...]

For example on OpenSim's models (https://github.com/opensim-org/opensim-models, Apache-2.0;
not shipped): ``PYTHONPATH=src python tools/osim_scale_sweep.py opensim-models/Models``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from osim_scale import numeric_leaves, opensim_scale  # noqa: E402

_SETUP = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><ScaleTool name="scaled"><mass>70</mass>
<GenericModelMaker><model_file>{model}</model_file></GenericModelMaker>
<ModelScaler><apply>true</apply><scaling_order> manualScale</scaling_order>
<ScaleSet><objects>{scales}</objects></ScaleSet>
<preserve_mass_distribution>true</preserve_mass_distribution>
<output_model_file>opensim_scaled.osim</output_model_file></ModelScaler>
<MarkerPlacer><apply>false</apply></MarkerPlacer></ScaleTool></OpenSimDocument>
"""


def sweep(path: Path) -> str:
    """One model's line (above)."""
    from fccf.bodies.osim import xml_safe
    from musclealloc.scaling import ScaleSetup, scale_model

    text = path.read_text(encoding="utf-8")
    bodies = [b.get("name") for b in ET.fromstring(xml_safe(text)).iter("Body")
              if b.get("name")]
    rng = np.random.default_rng(zlib.crc32(path.stem.encode()))
    manual = {b: (f, f, f) for b in bodies for f in [round(float(rng.uniform(0.9, 1.1)), 3)]}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copy(path, folder / path.name)
        scales = "".join(f"<Scale><scales> {s[0]} {s[1]} {s[2]}</scales><segment>{b}</segment>"
                         "<apply>true</apply></Scale>" for b, s in manual.items())
        (folder / "setup.xml").write_text(_SETUP.format(model=path.name, scales=scales))
        try:
            ref = numeric_leaves(opensim_scale(folder / "setup.xml", folder))
        except Exception as exc:  # noqa: BLE001 - the line says it
            return f"{path.stem:38s} OpenSim failed: {str(exc).strip().splitlines()[-1][:90]}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sm = scale_model(path, ScaleSetup(scaling_order=("manualScale",), manual=manual,
                                              mass_kg=70.0))
        except Exception as exc:  # noqa: BLE001 - the line says it
            return f"{path.stem:38s} refused: {str(exc).splitlines()[0][:100]}"
    ours = numeric_leaves(sm.text)
    missing = [k for k in ref if k not in ours and "FrameGeometry" not in k]
    geo = lengths = 0.0
    for k, v in ref.items():
        if k not in ours or ours[k].shape != v.shape:
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            same = (ours[k] == v) | (np.isnan(v) & np.isnan(ours[k]))
            rel = float(np.max(np.where(same, 0.0, np.abs(ours[k] - v)
                                        / np.maximum(np.abs(v), 1e-12))))
        if "Muscle" in k and k.endswith(("optimal_fiber_length", "tendon_slack_length")):
            lengths = max(lengths, rel)
        else:
            geo = max(geo, rel)
    return (f"{path.stem:38s} numbers {len(ref):5d}, missing {len(missing)}, geometry "
            f"{geo:.1e}, muscle lengths {lengths:.1e}, not scaled {len(sm.not_scaled)}"
            + (f", notes {len(sm.notes)}" if sm.notes else ""))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+", type=Path, help=".osim files or folders")
    args = ap.parse_args(argv)
    files = sorted({f for p in args.paths for f in ([p] if p.is_file() else p.rglob("*.osim"))})
    for f in files:
        print(sweep(f), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
