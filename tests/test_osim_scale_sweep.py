"""``tools/osim_scale_sweep.py``: one line per OpenSim model comparing the package's scaling with
OpenSim's ScaleTool (uniform manual scales, 70 kg). References: OpenSim 4.6 itself, on the
shipped gait10dof18musc (every number within 1e-12: arithmetic only) and on arm26 (its two
muscles over wrap ellipsoids not scaled: 2, and its three over the cylinder TRI off by their
wraps' lengths)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from tool_scripts import load_script

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    return load_script("tools/osim_scale_sweep.py")


@pytest.mark.opensim
def test_each_model_gets_its_line_against_opensim(capsys):
    pytest.importorskip("opensim")
    g10 = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "gait10dof18musc.osim"
    arm = ROOT / "tests" / "data" / "opensim" / "arm26_planar.osim"
    assert _tool().main([str(g10), str(arm)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    pat = (r"(\S+) +numbers +(\d+), missing (\d+), geometry (\S+), muscle lengths (\S+), "
           r"not scaled (\d+)")
    g10_line, arm_line = (re.match(pat, ln).groups() for ln in lines)  # (sorted by path)
    assert arm_line[0] == "arm26_planar" and g10_line[0] == "gait10dof18musc"
    assert int(g10_line[1]) > 600 and g10_line[2] == "0" and g10_line[5] == "0"
    assert float(g10_line[3]) < 1e-12 and float(g10_line[4]) < 1e-12
    assert float(arm_line[3]) < 1e-12 and arm_line[5] == "2"
