"""OpenSim 4.6's muscle paths over wrap cylinders, for ``tests/test_wrapping.py``.

Model: ``tests/data/opensim/arm26_planar.osim`` (OpenSim's arm26 with its shoulder and elbow axes
set to z; see ``tests/data/opensim/SOURCES.md``). Its muscles TRIlat, TRImed and BRA wrap over
the cylinder ``TRI`` on the humerus (tilted 8° from z); BICshort has no wrap.

Writes ``tests/data/opensim/arm26_wrap_paths.csv``: at 24 poses (shoulder elevation and elbow
flexion, rad), each muscle's length (m) and moment arms about both coordinates (m), by OpenSim
twice: ``variant = single`` is the file as it is (one wrap on the path: OpenSim takes the
tangent points' heights from a plane, without correcting them), ``variant = corrected`` the same
model with an inactive second wrap object on each wrapped path (:func:`corrected_model`), which
makes OpenSim iterate its tangent points to within 0.1° of tangency (and the same for the
other wrapped paths, not compared). The package's path is the
exact geodesic; the test checks it against both.

Run (needs ``pip install -e ".[opensim]"``)::

    python benchmarks/opensim_wrap_reference.py
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "tests" / "data" / "opensim" / "arm26_planar.osim"
OUT = ROOT / "tests" / "data" / "opensim" / "arm26_wrap_paths.csv"
MUSCLES = ("TRIlat", "TRImed", "BRA", "BICshort")
COORDS = ("r_shoulder_elev", "r_elbow_flex")


def poses() -> pd.DataFrame:
    """24 poses over the coordinates' ranges (none at a symmetric, degenerate wrap)."""
    rng = np.random.default_rng(0)
    sh = np.r_[np.linspace(-1.2, 2.5, 12), rng.uniform(-1.5, 3.1, 12)] + 0.0037
    el = np.r_[np.linspace(0.01, 2.25, 12), rng.uniform(0.0, 2.26, 12)] + 0.0011
    return pd.DataFrame({"pose": np.arange(24), COORDS[0]: sh, COORDS[1]: el})


def corrected_model(text: str, body: str = "r_humerus") -> str:
    """The model with an inactive cylinder ``inactive_twin`` on ``body`` and a PathWrap over it
    added to every PathWrapSet (OpenSim then runs its tangency correction on every wrapped
    path: it skips it only when a path has one wrap; the package skips inactive wrap
    objects)."""
    twin = ('<WrapCylinder name="inactive_twin"><active>false</active><xyz_body_rotation>0 0 0'
            "</xyz_body_rotation><translation>0 0 0</translation><quadrant>all</quadrant>"
            "<radius>0.001</radius><length>0.001</length></WrapCylinder>")
    at = text.index("<WrapObjectSet", text.index(f'<Body name="{body}"'))
    at = text.index("<objects>", at) + len("<objects>")
    text = text[:at] + twin + text[at:]
    extra = ('<PathWrap name="twin"><wrap_object>inactive_twin</wrap_object>'
             "<method>hybrid</method><range>-1 -1</range></PathWrap>")
    return re.sub(r"(</PathWrap>)(\s*</objects>)", lambda m: m.group(1) + extra + m.group(2),
                  text)


def opensim_paths(osim, model_file: Path, table: pd.DataFrame) -> pd.DataFrame:
    """OpenSim's lengths and moment arms at the poses of ``table``."""
    model = osim.Model(str(model_file))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    rows = []
    for _, pose in table.iterrows():
        for c in COORDS:
            cs.get(c).setValue(state, float(pose[c]), False)
        model.realizePosition(state)
        for name in MUSCLES:
            mus = model.getMuscles().get(name)
            row = {"pose": int(pose["pose"]), "muscle": name, "length": mus.getLength(state)}
            for c in COORDS:
                row[f"r_{c}"] = mus.computeMomentArm(state, cs.get(c))
            rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from opensim_reference import import_opensim

    osim = import_opensim()
    table = poses()
    text = MODEL.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        twin = Path(tmp) / "arm26_corrected.osim"
        twin.write_text(corrected_model(text))
        parts = []
        for variant, path in (("single", MODEL), ("corrected", twin)):
            ref = opensim_paths(osim, path, table)
            ref.insert(0, "variant", variant)
            parts.append(ref)
    out = pd.concat(parts, ignore_index=True).merge(table, on="pose")
    out.to_csv(OUT, index=False, float_format="%.12g")
    print(f"wrote {OUT.relative_to(ROOT)} ({len(out)} rows)")


if __name__ == "__main__":
    main()
