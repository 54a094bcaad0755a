"""OpenSim 4.6's ScaleTool on three models, for ``tests/test_scaling.py``.

Cases (``tests/osim_scale.py``): gait10dof18musc and gait2354 scaled with the shipped
``subject01_Setup_Scale.xml`` (measurements on subject01's static trial, manual femur and tibia
scales, 72.6 kg, the gait2354 marker set added), arm26 (its wrap cylinders) with manual
non-uniform scales and masses scaled by volume, gait10dof18musc with the setup's marker
placement on (``gait10dof18musc_placed``), and Rajagopal2016 (walker knees, coupled patellae,
wrap cylinders) with manual scales (``rajagopal``). Writes, per case,
``tests/data/opensim/scale_<case>_opensim.csv``: every number of the model OpenSim writes,
keyed by where it is in the file (``numeric_leaves``), values space-separated (17 digits); for
the placed case also the static pose's coordinates (``static_pose/<coordinate>``, rad or m,
the 8 decimals of OpenSim's ``.mot``).

Run (needs ``pip install -e ".[opensim]"``)::

    python benchmarks/opensim_scale_reference.py
"""

from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from osim_scale import CASES, case_folder, numeric_leaves, opensim_scale, reference_csv  # noqa: E402


def main() -> None:
    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            setup = case_folder(case, Path(tmp))
            leaves = numeric_leaves(opensim_scale(setup, Path(tmp)))
            pose = Path(tmp) / "static_pose.mot"
            if pose.exists():  # the marker placement's static pose (its 8 decimals)
                lines = pose.read_text().splitlines()
                i = lines.index("endheader")
                for h, v in zip(lines[i + 1].split("\t"), lines[i + 2].split(), strict=True):
                    if h.endswith("/value"):
                        leaves[f"static_pose/{h.split('/')[-2]}"] = [float(v)]
        out = reference_csv(case)
        with out.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["key", "values"])
            for k, v in leaves.items():
                w.writerow([k, " ".join(repr(float(x)) for x in v)])
        print(f"{out}: {len(leaves)} numbers")


if __name__ == "__main__":
    main()
